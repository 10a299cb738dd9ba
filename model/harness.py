"""The one training harness of every network here (baseline forecaster, refiner).

It owns what does not depend on the model: AdamW with a linear warm-up and cosine decay per step, torchrun DDP
(gloo on CPU, nccl on GPU), atomic checkpoints, exact resume, a JSON-lines log and epoch-end validation with the
best epoch kept. A model plugs in a `Task`: its network, its batches, its loss and its validation.

Checkpoint schema (every .pt the project writes or ships), loaded with `torch.load(weights_only=True)`:
    {"config": network config (dict: rebuilds the network), "state_dict": its weights,
     "meta": {"train_config": the run's TrainConfig (dict), "epoch", "step", "lineage", ... ,
              "train_state": optimiser, schedule, counters and RNG states (last.pt only)}}
Files in `out_dir`: last.pt (resume), best.pt (best validation epoch, no train_state), log.jsonl.
"""

from __future__ import annotations

import json
import math
import os
import random
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import torch
import torch.distributed as dist
from torch import Tensor, nn
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

CHECKPOINT_KEYS = ("config", "state_dict", "meta")


# --- processes -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Dist:
    """This process's place in a torchrun group (rank 0 of 1 without torchrun)."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed() -> Dist:
    """Join the torchrun process group when WORLD_SIZE > 1 (nccl with CUDA, else gloo)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    cuda = torch.cuda.is_available()
    if world == 1:
        return Dist(device=torch.device("cuda" if cuda else "cpu"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if cuda:
        torch.cuda.set_device(local)
    dist.init_process_group("nccl" if cuda else "gloo")
    return Dist(dist.get_rank(), world, torch.device(f"cuda:{local}" if cuda else "cpu"))


def close_distributed(d: Dist) -> None:
    if d.world > 1:
        dist.destroy_process_group()


def shard(batches: list[Any], d: Dist) -> list[Any]:
    """This rank's share of an epoch's batches; every rank gets the same number."""
    if d.world == 1:
        return batches
    per_rank = len(batches) // d.world
    return batches[d.rank :: d.world][:per_rank]


# --- optimisation --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrainSettings:
    """The fields every model's TrainConfig has (it subclasses this): what the harness reads, the scene subsets
    and the threads. Each TrainConfig sets its own defaults and adds its model's fields."""

    epochs: int = 10
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 300
    min_lr_ratio: float = 0.01  # the cosine ends at this fraction of the peak lr
    grad_clip: float = 1.0
    ckpt_every_steps: int = 200  # last.pt every N optimiser steps (and at every epoch end); 0 = epoch ends only
    seed: int = 0
    num_threads: int = 1  # torch intra-op threads per process
    max_train_scenes: int = 0  # 0 = all; else a subset (smoke runs, go/no-go protocols)
    max_val_scenes: int = 0  # 0 = all


def lr_factor(step: int, total: int, warmup: int, min_ratio: float) -> float:
    """Linear warm-up over `warmup` steps, then cosine decay to `min_ratio` of the peak at step `total`."""
    if step < warmup:
        return (step + 1) / warmup
    t = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * t))


def make_optimizer(
    params: Iterable[tuple[str, nn.Parameter]],
    cfg: TrainSettings,
    total_steps: int,
    decays: Callable[[str, nn.Parameter], bool],
) -> tuple[torch.optim.AdamW, torch.optim.lr_scheduler.LambdaLR]:
    """AdamW (weight decay on the parameters `decays` names) and `lr_factor` applied per step."""
    named = list(params)
    groups = [
        {"params": [p for n, p in named if decays(n, p)], "weight_decay": cfg.weight_decay},
        {"params": [p for n, p in named if not decays(n, p)], "weight_decay": 0.0},
    ]
    opt = torch.optim.AdamW([g for g in groups if g["params"]], lr=cfg.lr)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: lr_factor(s, total_steps, cfg.warmup_steps, cfg.min_lr_ratio)
    )
    return opt, sched


# --- checkpoints ---------------------------------------------------------------------------------------


def save_checkpoint(path: Path, config: dict[str, Any], state_dict: dict[str, Tensor], meta: dict[str, Any]) -> None:
    """Write {config, state_dict, meta} atomically (a temporary file, then a rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save({"config": config, "state_dict": state_dict, "meta": meta}, tmp)
    tmp.replace(path)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """A checkpoint of this project's schema, loaded weights-only (no code runs from the file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # pickle errors, foreign objects refused by the weights-only unpickler
        raise ValueError(f"{path}: not a checkpoint of this project ({e.__class__.__name__}: {e})") from e
    if not isinstance(ckpt, dict) or set(ckpt) != set(CHECKPOINT_KEYS):
        keys = sorted(ckpt) if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(
            f"{path}: not a {{config, state_dict, meta}} checkpoint (has {keys}); a checkpoint of an earlier "
            "version converts with scripts/convert_checkpoints.py"
        )
    return ckpt


LINEAGE_KEYS = ("epoch", "step", "train_seconds", "best", "train_config", "truncated")


def lineage_of(ckpt: dict[str, Any]) -> list[dict[str, Any]]:
    """The runs a checkpoint descends from, oldest first, itself last (for a run that starts from its weights)."""
    meta = ckpt["meta"]
    return [*meta.get("lineage", []), {k: meta.get(k) for k in LINEAGE_KEYS}]


def shippable(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The checkpoint without its training state (optimiser, schedule, RNG): what the project ships."""
    return {**ckpt, "meta": {k: v for k, v in ckpt["meta"].items() if k != "train_state"}}


# --- the loop ------------------------------------------------------------------------------------------


class Task(Protocol):
    """What a model brings to the harness."""

    net: nn.Module  # the bare network (the harness wraps it for DDP)
    lineage: list[dict[str, Any]]  # the runs its initial weights came from, oldest first (`lineage_of`; [] if fresh)

    def network_config(self) -> dict[str, Any]: ...

    def train_batches(self, epoch: int, d: Dist) -> list[Any]:
        """This rank's batches of one training epoch (anything `loss` takes; seeded by epoch)."""
        ...

    def loss(self, model: nn.Module, batch: Any) -> tuple[Tensor, int]:
        """(scalar loss, scenes in the batch) of one training batch; `model` may be the DDP wrapper."""
        ...

    def validate(self) -> dict[str, float]:
        """Metrics of the current weights on the validation scenes (rank 0; {} without validation)."""
        ...

    def rng_state(self) -> dict[str, Any]: ...

    def set_rng_state(self, state: dict[str, Any]) -> None: ...


class Harness:
    """Trains one `Task` into `out_dir`; `fit` runs the remaining epochs, `resume` restores last.pt exactly."""

    def __init__(
        self,
        task: Task,
        cfg: TrainSettings,
        out_dir: Path,
        d: Dist | None = None,
        decays: Callable[[str, nn.Parameter], bool] = lambda n, p: True,
        best_key: str = "minJointFDE",
        best_meta: dict[str, Any] | None = None,
        find_unused_parameters: bool = False,
    ) -> None:
        """decays: which parameters get weight decay; best_key: the validation metric that picks best.pt (lower
        is better); best_meta: recorded in best.pt besides the run's meta and its validation metrics;
        find_unused_parameters: for DDP, when some parameters get no gradient in a step (the baseline's)."""
        self.task, self.cfg, self.out, self.d = task, cfg, Path(out_dir), d or Dist()
        self.best_key, self.best_meta = best_key, best_meta or {}
        self.model: nn.Module = (
            DistributedDataParallel(task.net, find_unused_parameters=find_unused_parameters)
            if self.d.world > 1
            else task.net
        )
        self.steps_per_epoch = len(task.train_batches(0, self.d))
        trainable = [(n, p) for n, p in task.net.named_parameters() if p.requires_grad]
        self.opt, self.sched = make_optimizer(trainable, cfg, cfg.epochs * self.steps_per_epoch, decays)
        self.epoch, self.step, self.batch_in_epoch = 0, 0, 0
        self.best, self.train_seconds = math.inf, 0.0
        self._counted_at = time.perf_counter()  # train_seconds counts optimisation time up to here
        self.lineage: list[dict[str, Any]] = list(task.lineage)  # replaced by last.pt's on resume

    # --- state -------------------------------------------------------------------------------------------
    def meta(self) -> dict[str, Any]:
        """What every checkpoint of this run records besides the weights."""
        return {
            "train_config": asdict(self.cfg),  # type: ignore[call-overload]
            "epoch": self.epoch,
            "step": self.step,
            "best": self.best,
            "train_seconds": self.train_seconds,
            "lineage": self.lineage,
        }

    def train_state(self) -> dict[str, Any]:
        return {
            "optimizer": self.opt.state_dict(),
            "scheduler": self.sched.state_dict(),
            "batch_in_epoch": self.batch_in_epoch,
            "rng": {
                "torch": torch.get_rng_state(),
                "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
                "python": random.getstate(),
                "task": self.task.rng_state(),
            },
        }

    def save(self, name: str = "last.pt", extra: dict[str, Any] | None = None, training: bool = True) -> None:
        """out_dir/name with the run's meta (+ `extra`), and with the training state unless `training` is False."""
        if not self.d.main:
            return
        meta = {**self.meta(), **(extra or {}), **({"train_state": self.train_state()} if training else {})}
        save_checkpoint(self.out / name, self.task.network_config(), self.task.net.state_dict(), meta)

    def resume(self) -> bool:
        """Restore out_dir/last.pt (weights, optimiser, schedule, counters, RNGs); False when there is none."""
        path = self.out / "last.pt"
        if not path.exists():
            return False
        ckpt = load_checkpoint(path, "cpu")  # RNG states must stay on the CPU; load_state_dict copies to the device
        meta, state = ckpt["meta"], ckpt["meta"]["train_state"]
        self.task.net.load_state_dict(ckpt["state_dict"])
        self.opt.load_state_dict(state["optimizer"])
        self.sched.load_state_dict(state["scheduler"])
        self.epoch, self.step, self.batch_in_epoch = meta["epoch"], meta["step"], state["batch_in_epoch"]
        if self.batch_in_epoch < 0:  # converted from a schema that did not record it (scripts/convert_checkpoints)
            self.batch_in_epoch = self.step - self.epoch * self.steps_per_epoch
        self.best, self.train_seconds, self.lineage = meta["best"], meta["train_seconds"], meta["lineage"]
        torch.set_rng_state(state["rng"]["torch"])
        if state["rng"].get("cuda") and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["rng"]["cuda"])
        random.setstate(state["rng"]["python"])
        self.task.set_rng_state(state["rng"]["task"])
        return True

    def log(self, record: dict[str, Any]) -> None:
        if self.d.main:
            self.out.mkdir(parents=True, exist_ok=True)
            with open(self.out / "log.jsonl", "a") as f:
                f.write(json.dumps({"time": time.time(), **record}) + "\n")

    # --- loop --------------------------------------------------------------------------------------------
    def train_epoch(self) -> dict[str, float]:
        """The rest of the current epoch (from `batch_in_epoch` on, after a resume); loss and scenes/s."""
        cfg = self.cfg
        self.model.train()
        todo = self.task.train_batches(self.epoch, self.d)[self.batch_in_epoch :]
        bar = tqdm(total=len(todo), desc=f"epoch {self.epoch}", disable=not self.d.main, leave=False)
        t0, scenes, total = time.perf_counter(), 0, 0.0
        self._counted_at = t0
        for done, batch in enumerate(todo, start=1):
            loss, n = self.task.loss(self.model, batch)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.task.net.parameters(), cfg.grad_clip)
            self.opt.step()
            self.sched.step()
            self.step += 1
            self.batch_in_epoch += 1
            scenes += n * self.d.world
            total += loss.item()
            rate = scenes / (time.perf_counter() - t0)
            bar.set_postfix(loss=f"{total / done:.3f}", scenes_s=f"{rate:.1f}")
            bar.update()
            if self.step % 20 == 0:
                lr = self.sched.get_last_lr()[0]
                self.log(
                    {
                        "kind": "train",
                        "epoch": self.epoch,
                        "step": self.step,
                        "loss": loss.item(),
                        "lr": lr,
                        "scenes_per_s": rate,
                    }
                )
            if cfg.ckpt_every_steps and self.step % cfg.ckpt_every_steps == 0:
                self._count_time()
                self.save()
        bar.close()
        self._count_time()
        elapsed = time.perf_counter() - t0
        return {"loss": total / max(1, len(todo)), "scenes_per_s": scenes / max(1e-9, elapsed)}

    def _count_time(self) -> None:
        """Add the optimisation time since the last count to train_seconds (so a resumed run keeps it)."""
        now = time.perf_counter()
        self.train_seconds += now - self._counted_at
        self._counted_at = now

    def fit(
        self,
        on_best: Callable[[Harness, dict[str, float]], None] | None = None,
        on_epoch: Callable[[Harness, dict[str, float]], None] | None = None,
    ) -> dict[str, float]:
        """Train the remaining epochs; after each, validate and keep best.pt (by `best_key`; then
        `on_best(harness, best metrics)`) and last.pt, then `on_epoch(harness, validation metrics)`.
        Returns the best epoch's metrics of this call."""
        best: dict[str, float] = {}
        while self.epoch < self.cfg.epochs:
            train = self.train_epoch()
            self.epoch += 1
            self.batch_in_epoch = 0
            val = self.task.validate() if self.d.main else {}
            self.log(
                {
                    "kind": "epoch",
                    "epoch": self.epoch,
                    "step": self.step,
                    "train_seconds": self.train_seconds,
                    **train,
                    **val,
                }
            )
            if val and val[self.best_key] < self.best:
                self.best = val[self.best_key]
                best = {"epoch": self.epoch, "step": self.step, **val}
                self.save("best.pt", {**self.best_meta, "val_metrics": val}, training=False)
                if on_best is not None and self.d.main:
                    on_best(self, best)
            self.save()
            if on_epoch is not None:
                on_epoch(self, val)
            if self.d.main:
                tqdm.write(json.dumps({"epoch": self.epoch, **train, **val}))
        return best
