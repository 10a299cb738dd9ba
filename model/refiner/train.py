"""Refiner training loop: AdamW + warmup/cosine, joint WTA Huber loss, per-epoch validation, resumable, DDP.

Run one process (`srefiner train-refiner --config model/configs/refiner.json`) or several with
`torchrun --nproc_per_node N -m tools.cli train-refiner ...` (gloo on CPU, nccl on GPU); batches are
sharded by rank. Outputs in `out_dir`: last.pt (resume state), best.pt (+ best_metrics.json, config.json)
chosen by validation minJointFDE, log.jsonl (one JSON object per line).
"""

from __future__ import annotations

import json
import math
import os
import random
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from model import metrics
from model.batching import batch_indices, subset_indices
from model.data import split
from model.data.dataset import SceneDataset
from model.data.interaction import default_data_root
from model.data.scene import SceneBatch, collate, hide_history
from model.physics import predict_physics
from model.refiner.config import TrainConfig, config_to_dict
from model.refiner.data import Predictions, gt_noise_modes, perturb_modes
from model.refiner.loss import refinement_loss
from model.refiner.network import SRefiner
from model.torch_batch import REFINER_INPUTS

INPUTS = REFINER_INPUTS  # the ONNX contract's input names, in order


@dataclass(frozen=True)
class Dist:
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


class ModeSource:
    """Initial modes Y0 of a batch: cached baseline predictions, or a configured stand-in where missing."""

    def __init__(self, cfg: TrainConfig, recordings: list[str]) -> None:
        self.cfg = cfg
        self.preds = Predictions(cfg.pred_dir, recordings, missing_ok=cfg.fallback_modes != "none")
        self.mix = Predictions(cfg.mix_pred_dir, recordings) if cfg.mix_prob > 0 else None
        self.rng = np.random.default_rng(cfg.seed)

    def __call__(self, batch: SceneBatch, scene_ids: list[tuple[str, int]], augment: bool = False) -> np.ndarray:
        modes = self._modes(batch, scene_ids)
        if augment and self.mix is not None:
            other = self.mix.batch(scene_ids, batch.pose.shape[1])
            pick = self.rng.random(len(scene_ids)) < self.cfg.mix_prob
            modes = np.where(pick[:, None, None, None, None], other, modes)
        if augment and self.cfg.physics_prob > 0:
            pick = self.rng.random(len(scene_ids)) < self.cfg.physics_prob
            if pick.any():
                physics = predict_physics(batch.hist_xy, batch.hist_mask, batch.pose)
                modes = np.where(pick[:, None, None, None, None], physics, modes)
        if augment and self.cfg.augment_prob > 0:
            c = self.cfg
            std = (c.augment_speed_std, c.augment_heading_std)
            modes = perturb_modes(modes, batch.pose, c.augment_prob, *std, self.rng)
        return modes

    def _modes(self, batch: SceneBatch, scene_ids: list[tuple[str, int]]) -> np.ndarray:
        if all(s in self.preds for s in scene_ids):
            return self.preds.batch(scene_ids, batch.pose.shape[1])
        if self.cfg.fallback_modes == "physics":
            return predict_physics(batch.hist_xy, batch.hist_mask, batch.pose)
        return gt_noise_modes(batch, self.cfg.model.modes, 1.0, self.rng)


def shard_batches(
    scenes: np.ndarray, counts: np.ndarray | None, batch_size: int, seed: int, d: Dist
) -> list[np.ndarray]:
    """Scene indices per batch of this rank; every rank gets the same number of batches.

    With `counts` (agents per scene) the batches group similar agent counts in a seeded random order
    (training); without, they follow `scenes` in order (validation).
    """
    if counts is None:
        batches = [scenes[i : i + batch_size] for i in range(0, len(scenes), batch_size)]
    else:
        batches = [scenes[b] for b in batch_indices(counts[scenes], batch_size, seed)]
    per_rank = len(batches) // d.world if d.world > 1 else len(batches)
    return batches[d.rank :: d.world][:per_rank]


def to_device(
    batch: SceneBatch, modes: np.ndarray, device: torch.device, embeds: np.ndarray | None = None
) -> dict[str, torch.Tensor]:
    arrays = {**batch.as_dict(), "modes": modes}
    keys = (*INPUTS, "fut_xy", "fut_mask", "scored")
    out = {k: torch.from_numpy(np.ascontiguousarray(arrays[k])).to(device) for k in keys}
    if embeds is not None:
        out["mode_embed"] = torch.from_numpy(embeds).to(device)
    return out


def run_net(net: nn.Module, x: dict[str, torch.Tensor]) -> torch.Tensor:
    """The refiner on a `to_device` dict (mode embeddings passed where present)."""
    extra = {"mode_embed": x["mode_embed"]} if "mode_embed" in x else {}
    return net(*(x[k] for k in INPUTS), **extra)


def make_optimizer(model: nn.Module, cfg: TrainConfig, total_steps: int) -> tuple[Any, Any]:
    """AdamW (no decay on biases, norms, embeddings) and linear warmup + cosine decay per step."""
    decay = [p for n, p in model.named_parameters() if p.dim() >= 2 and "iter_embed" not in n]
    rest = [p for n, p in model.named_parameters() if not (p.dim() >= 2 and "iter_embed" not in n)]
    opt = torch.optim.AdamW(
        [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": rest, "weight_decay": 0.0}],
        lr=cfg.lr,
    )

    def factor(step: int) -> float:
        if step < cfg.warmup_steps:
            return (step + 1) / cfg.warmup_steps
        t = min(1.0, (step - cfg.warmup_steps) / max(1, total_steps - cfg.warmup_steps))
        return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * t))

    return opt, torch.optim.lr_scheduler.LambdaLR(opt, factor)


class Trainer:
    """Owns model, optimiser, data and bookkeeping of one run."""

    def __init__(
        self, cfg: TrainConfig, d: Dist, train_ds: SceneDataset, val_ds: SceneDataset | None
    ) -> None:
        self.cfg, self.d = cfg, d
        self.out = Path(cfg.out_dir)
        self.train_ds, self.val_ds = train_ds, val_ds
        self.train_scenes = subset_indices(len(train_ds), cfg.max_train_scenes, cfg.seed)
        self.agent_counts = train_ds.num_agents()
        self.modes = ModeSource(cfg, train_ds.recordings + (val_ds.recordings if val_ds else []))
        torch.manual_seed(cfg.seed)
        self.net = SRefiner(cfg.model).to(d.device)
        if cfg.init_checkpoint:
            init = torch.load(cfg.init_checkpoint, map_location=d.device, weights_only=False)
            self.net.load_state_dict(init["model"])
        self.model: nn.Module = DistributedDataParallel(self.net) if d.world > 1 else self.net
        self.steps_per_epoch = len(shard_batches(self.train_scenes, None, cfg.batch_size, 0, d))
        self.opt, self.sched = make_optimizer(self.net, cfg, cfg.epochs * self.steps_per_epoch)
        self.epoch, self.step, self.batch_in_epoch, self.best_fde = 0, 0, 0, math.inf

    # --- state ---------------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        return {
            "model": self.net.state_dict(),
            "optimizer": self.opt.state_dict(),
            "scheduler": self.sched.state_dict(),
            "epoch": self.epoch,
            "step": self.step,
            "batch_in_epoch": self.batch_in_epoch,
            "best_fde": self.best_fde,
            "rng": {
                "torch": torch.get_rng_state(),
                "numpy": self.modes.rng.bit_generator.state,
                "python": random.getstate(),
            },
            "config": config_to_dict(self.cfg),
        }

    def save(self, name: str = "last.pt") -> None:
        if self.d.main:
            self.out.mkdir(parents=True, exist_ok=True)
            tmp = self.out / f".{name}.tmp"
            torch.save(self.state(), tmp)
            tmp.replace(self.out / name)

    def resume(self) -> bool:
        path = self.out / "last.pt"
        if not path.exists():
            return False
        s = torch.load(path, map_location=self.d.device, weights_only=False)
        self.net.load_state_dict(s["model"])
        self.opt.load_state_dict(s["optimizer"])
        self.sched.load_state_dict(s["scheduler"])
        self.epoch, self.step, self.batch_in_epoch = s["epoch"], s["step"], s["batch_in_epoch"]
        self.best_fde = s["best_fde"]
        torch.set_rng_state(s["rng"]["torch"])
        self.modes.rng.bit_generator.state = s["rng"]["numpy"]
        random.setstate(s["rng"]["python"])
        return True

    def log(self, record: dict[str, Any]) -> None:
        if self.d.main:
            self.out.mkdir(parents=True, exist_ok=True)
            with open(self.out / "log.jsonl", "a") as f:
                f.write(json.dumps({"time": time.time(), **record}) + "\n")

    # --- loop ----------------------------------------------------------------------------------------
    def batches(
        self, ds: SceneDataset, idx: list[np.ndarray], augment: bool = False
    ) -> Iterator[tuple[SceneBatch, np.ndarray, np.ndarray | None]]:
        """(batch, modes, per-mode embeddings or None) per index array."""
        embed = self.cfg.model.mode_embed_dim > 0
        for b in idx:
            ids = [ds.scene_id(int(i)) for i in b]
            batch = collate([ds[int(i)] for i in b])
            if augment and self.cfg.history_dropout > 0:
                hide = self.modes.rng.random(batch.agent_mask.shape) < self.cfg.history_dropout
                batch = hide_history(batch, hide)
            emb = self.modes.preds.embeds(ids, batch.pose.shape[1]) if embed else None
            yield batch, self.modes(batch, ids, augment), emb

    def train_epoch(self) -> dict[str, float]:
        cfg = self.cfg
        self.model.train()
        seed = cfg.seed + self.epoch
        idx = shard_batches(self.train_scenes, self.agent_counts, cfg.batch_size, seed, self.d)
        idx = idx[self.batch_in_epoch :]
        bar = tqdm(total=len(idx), desc=f"epoch {self.epoch}", disable=not self.d.main, leave=False)
        t0, scenes, total = time.perf_counter(), 0, 0.0
        for batch, modes, emb in self.batches(self.train_ds, idx, augment=True):
            x = to_device(batch, modes, self.d.device, emb)
            out = run_net(self.model, x)
            loss = refinement_loss(
                out,
                x["fut_xy"],
                x["fut_mask"],
                x["agent_mask"],
                x["scored"],
                cfg.huber_beta,
                cfg.regress == "scored",
                cfg.final_weight,
            )
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.net.parameters(), cfg.grad_clip)
            self.opt.step()
            self.sched.step()
            self.step += 1
            self.batch_in_epoch += 1
            scenes += len(batch.pose) * self.d.world
            total += loss.item()
            rate = scenes / (time.perf_counter() - t0)
            bar.set_postfix(loss=f"{total / max(1, self.batch_in_epoch):.3f}", scenes_s=f"{rate:.1f}")
            bar.update()
            if self.step % 20 == 0:
                self.log(
                    {
                        "kind": "train",
                        "epoch": self.epoch,
                        "step": self.step,
                        "loss": loss.item(),
                        "lr": self.sched.get_last_lr()[0],
                        "scenes_per_s": rate,
                    }
                )
            if cfg.ckpt_every_steps and self.step % cfg.ckpt_every_steps == 0:
                self.save()
        bar.close()
        n = max(1, len(idx))
        return {"loss": total / n, "scenes_per_s": scenes / max(1e-9, time.perf_counter() - t0)}

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """minJoint* of the refined and of the input modes on the validation scenes (rank 0 only)."""
        if self.val_ds is None or not self.d.main:
            return {}
        self.net.eval()
        scenes = subset_indices(len(self.val_ds), self.cfg.max_val_scenes, 0)
        idx = shard_batches(scenes, None, self.cfg.batch_size, 0, Dist())
        sources = {"": None, "physics_": predict_physics} if self.cfg.val_physics else {"": None}
        acc = {p: (metrics.Accumulator(), metrics.Accumulator()) for p in sources}
        for batch, cached, emb in self.batches(self.val_ds, idx):
            for prefix, forecaster in sources.items():
                modes = cached if forecaster is None else forecaster(batch.hist_xy, batch.hist_mask, batch.pose)
                x = to_device(batch, modes, self.d.device, emb)
                pred = run_net(self.net, x)[-1].cpu().numpy()
                metrics.score_batch(acc[prefix][0], pred, batch)  # padded agents are never scored
                metrics.score_batch(acc[prefix][1], modes, batch)
        out: dict[str, float] = {}
        for prefix, (refined, given) in acc.items():
            out.update({f"{prefix}{k}": v for k, v in refined.result().items()})
            out.update({f"{prefix}input_{k}": v for k, v in given.result().items()})
        return out

    def fit(self) -> dict[str, float]:
        best: dict[str, float] = {}
        while self.epoch < self.cfg.epochs:
            train = self.train_epoch()
            self.epoch += 1
            self.batch_in_epoch = 0
            val = self.validate()
            self.log({"kind": "epoch", "epoch": self.epoch, "step": self.step, **train, **val})
            if val and val["minJointFDE"] < self.best_fde:
                self.best_fde = val["minJointFDE"]
                best = {"epoch": self.epoch, "step": self.step, **val}
                self._save_best(best)
            self.save()
            if self.d.main:
                tqdm.write(json.dumps({"epoch": self.epoch, **train, **val}))
        return best

    def _save_best(self, best: dict[str, float]) -> None:
        if not self.d.main:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        torch.save(
            {"model": self.net.state_dict(), "config": config_to_dict(self.cfg.model)}, self.out / "best.pt"
        )
        (self.out / "best_metrics.json").write_text(json.dumps(best, indent=2))
        (self.out / "config.json").write_text(json.dumps(config_to_dict(self.cfg), indent=2))


def load_datasets(cfg: TrainConfig, data_root: Path | None) -> tuple[SceneDataset, SceneDataset]:
    """Train and validation scene caches (built from `data_root` where missing)."""
    root = data_root or default_data_root()
    cache = Path(cfg.cache_dir)
    return (
        SceneDataset(cache, split.train_recordings(root), root),
        SceneDataset(cache, split.val_recordings(root), root),
    )


def run(cfg: TrainConfig, resume: bool = False, data_root: Path | None = None) -> dict[str, float]:
    """Train (optionally resuming from out_dir/last.pt); returns the best validation metrics."""
    torch.set_num_threads(cfg.num_threads)
    d = init_distributed()
    try:
        train_ds, val_ds = load_datasets(cfg, data_root)
        trainer = Trainer(cfg, d, train_ds, val_ds)
        if resume and trainer.resume() and d.main:
            tqdm.write(f"resumed from epoch {trainer.epoch} step {trainer.step}")
        if d.main:
            (Path(cfg.out_dir)).mkdir(parents=True, exist_ok=True)
            (Path(cfg.out_dir) / "config.json").write_text(json.dumps(config_to_dict(cfg), indent=2))
        return trainer.fit()
    finally:
        if d.world > 1:
            dist.destroy_process_group()
