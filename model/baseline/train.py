"""Training loop of the baseline forecaster: resumable, logged, validated on held-out recordings."""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from model.baseline.loss import joint_wta_loss
from model.baseline.network import BaselineConfig, BaselineForecaster, save_checkpoint
from model.data.scene import SceneBatch, collate
from model.torch_batch import BASELINE_INPUTS, to_torch


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings of `srefiner train-baseline`."""

    epochs: int = 10
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 300
    grad_clip: float = 1.0
    threads: int = 2
    seed: int = 0
    ckpt_every: int = 200
    max_val_scenes: int = 0  # 0 = all
    final_weight: float = 1.0  # winner selection: joint ADE + final_weight * joint FDE (see loss.py)
    final_reg_weight: float = 0.0  # extra Huber weight on the winner's last step (see loss.py)
    init_from: str = ""  # weights (and network config) of this checkpoint; fresh optimiser and schedule
    train_only: str = ""  # train only parameters whose name starts with this (e.g. "refine."); "" = all
    model: BaselineConfig = field(default_factory=BaselineConfig)


def lr_factor(step: int, total: int, warmup: int) -> float:
    """Linear warm-up then cosine decay to 1 % of the peak."""
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return 0.01 + 0.99 * 0.5 * (1.0 + math.cos(math.pi * progress))


LINEAGE_KEYS = ("epoch", "step", "train_seconds", "best_fde", "train_config")


def lineage_of(ckpt: dict) -> list[dict]:
    """The runs a checkpoint descends from, oldest first, itself last (what --init-from started from)."""
    return [*ckpt.get("lineage", []), {k: ckpt.get(k) for k in LINEAGE_KEYS}]


def load_initial_weights(model: BaselineForecaster, state: dict) -> None:
    """Load a checkpoint's weights; only the refinement stage may be missing from it (then it starts at zero
    offset, so the model starts exactly where the checkpoint was)."""
    missing, unexpected = model.load_state_dict(state, strict=False)
    bad = [k for k in missing if not k.startswith("refine.")]
    if bad or unexpected:
        raise ValueError(f"--init-from weights do not fit the network: missing {bad[:5]}, unexpected {unexpected[:5]}")


def trainable_parameters(model: BaselineForecaster, prefix: str) -> list[torch.nn.Parameter]:
    """Parameters whose name starts with `prefix` ("" = all); the others are frozen (requires_grad False)."""
    chosen = []
    for name, p in model.named_parameters():
        p.requires_grad_(name.startswith(prefix))
        if p.requires_grad:
            chosen.append(p)
    if not chosen:
        raise ValueError(f"--train-only {prefix!r} matches no parameter of the network")
    return chosen


def run_model(model: BaselineForecaster, batch: SceneBatch, with_embeddings: bool = False):  # noqa: ANN201
    """(modes, logits), or (modes, logits, per-mode embeddings (B, A, K, D)) with `with_embeddings`."""
    t = to_torch(batch)
    feeds = [t[name] for name in BASELINE_INPUTS]
    return model.forward_with_embeddings(*feeds) if with_embeddings else model(*feeds)


@torch.no_grad()
def validate(model: BaselineForecaster, batches) -> dict[str, float]:  # noqa: ANN001
    from model.metrics import Accumulator, score_batch

    model.eval()
    acc = Accumulator()
    for batch in batches:
        modes, _ = run_model(model, batch)
        score_batch(acc, modes.numpy(), batch)
    model.train()
    return acc.result()


class Trainer:
    """Owns model, optimiser, schedule and checkpoints in `out_dir` (last.pt, best.pt, log.jsonl)."""

    def __init__(self, cfg: TrainConfig, out_dir: Path, steps_per_epoch: int) -> None:
        torch.manual_seed(cfg.seed)
        torch.set_num_threads(cfg.threads)
        self.cfg, self.out = cfg, out_dir
        self.out.mkdir(parents=True, exist_ok=True)
        self.model = BaselineForecaster(cfg.model)
        self.lineage: list[dict] = []
        if cfg.init_from:
            init = torch.load(cfg.init_from, map_location="cpu", weights_only=False)
            load_initial_weights(self.model, init["state_dict"])
            self.lineage = lineage_of(init)
        params = trainable_parameters(self.model, cfg.train_only)
        self.opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.total = cfg.epochs * steps_per_epoch
        self.sched = torch.optim.lr_scheduler.LambdaLR(
            self.opt, lambda s: lr_factor(s, self.total, cfg.warmup_steps)
        )
        self.epoch, self.step, self.best_fde, self.train_seconds = 0, 0, float("inf"), 0.0

    def state(self) -> dict:
        return {
            "optimizer": self.opt.state_dict(),
            "scheduler": self.sched.state_dict(),
            "epoch": self.epoch,
            "step": self.step,
            "best_fde": self.best_fde,
            "train_seconds": self.train_seconds,
            "train_config": asdict(self.cfg),
            "lineage": self.lineage,
            "rng": torch.get_rng_state(),
        }

    def save(self, name: str, extra: dict | None = None) -> None:
        tmp = self.out / f"{name}.tmp"
        save_checkpoint(tmp, self.model, {**self.state(), **(extra or {})})
        tmp.replace(self.out / f"{name}.pt")

    def save_weights(self, path: Path) -> None:
        """Network config and weights only (an epoch end kept for averaging)."""
        save_checkpoint(path, self.model, {"epoch": self.epoch})

    def resume(self) -> bool:
        path = self.out / "last.pt"
        if not path.exists():
            return False
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
        self.model.load_state_dict(ckpt["state_dict"])
        self.opt.load_state_dict(ckpt["optimizer"])
        self.sched.load_state_dict(ckpt["scheduler"])
        self.epoch, self.step = ckpt["epoch"], ckpt["step"]
        self.best_fde, self.train_seconds = ckpt["best_fde"], ckpt.get("train_seconds", 0.0)
        self.lineage = ckpt.get("lineage", [])
        torch.set_rng_state(ckpt["rng"])
        return True

    def log(self, record: dict) -> None:
        with open(self.out / "log.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")

    def train_epoch(self, dataset, batches: list[np.ndarray], skip: int) -> float:
        """One pass over `batches` (scene indices); the first `skip` were done before a resume. Returns scenes/s."""
        scenes, t0 = 0, time.time()
        bar = tqdm(batches[skip:], desc=f"epoch {self.epoch}", initial=skip, total=len(batches))
        for idx in bar:
            batch = collate([dataset[int(i)] for i in idx])
            modes, logits = run_model(self.model, batch)
            t = to_torch(batch)
            mask = t["fut_mask"] & t["agent_mask"][..., None]
            loss, parts = joint_wta_loss(modes, logits, t["fut_xy"], mask, final_weight=self.cfg.final_weight,
                                          final_reg_weight=self.cfg.final_reg_weight)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.grad_clip)
            self.opt.step()
            self.sched.step()
            self.step += 1
            scenes += batch.agent_mask.shape[0]
            bar.set_postfix(loss=f"{parts['loss']:.3f}", lr=f"{self.sched.get_last_lr()[0]:.1e}")
            if self.step % 50 == 0:
                self.log({"step": self.step, "epoch": self.epoch, **parts, "lr": self.sched.get_last_lr()[0]})
            if self.step % self.cfg.ckpt_every == 0:
                self.train_seconds += time.time() - t0
                scenes_rate = scenes / max(1e-9, time.time() - t0)
                t0, scenes = time.time(), 0
                self.save("last")
                self.log({"step": self.step, "scenes_per_s": scenes_rate})
        self.train_seconds += time.time() - t0
        return scenes / max(1e-9, time.time() - t0)
