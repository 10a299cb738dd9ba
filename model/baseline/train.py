"""Baseline forecaster training on the shared harness (`model.harness`): its batches, joint WTA loss and
validation; the loop, AdamW + warm-up/cosine, DDP, checkpoints and resume are the harness's.

Outputs in `out_dir`: last.pt (resume), best.pt (best validation epoch), baseline.pt (best.pt without the
training state: what ships), epoch_E.pt (weights of the last `keep_epochs` epochs, for `average-baseline`),
log.jsonl.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from model import io_spec
from model.baseline.loss import joint_wta_loss
from model.baseline.network import BaselineConfig, BaselineForecaster
from model.batching import batch_indices
from model.config_io import build, load_train_config
from model.data.scene import SceneBatch, collate
from model.harness import (
    Dist,
    Harness,
    TrainSettings,
    close_distributed,
    init_distributed,
    lineage_of,
    load_checkpoint,
    save_checkpoint,
    shard,
    shippable,
)
from model.torch_batch import to_torch

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "baseline.json"


@dataclass(frozen=True)
class TrainConfig(TrainSettings):
    """One `srefiner train-baseline` run (values: model/configs/baseline.json, then --set overrides): the
    harness's fields (model.harness.TrainSettings) and the baseline's."""

    num_threads: int = 2
    model: BaselineConfig = field(default_factory=BaselineConfig)
    keep_epochs: int = 5  # keep the weights of the last N epoch ends (epoch_E.pt) for `average-baseline`
    final_weight: float = 1.0  # winner selection: joint ADE + final_weight * joint FDE (see loss.py)
    final_reg_weight: float = 0.0  # extra Huber weight on the winner's last step (see loss.py)
    init_from: str = ""  # weights (and network config) of this checkpoint; fresh optimiser and schedule
    train_only: str = ""  # train only parameters whose name starts with this (e.g. "refine."); "" = all


def load_config(path: str | Path = DEFAULT_CONFIG, **overrides: Any) -> TrainConfig:
    """The TrainConfig of a JSON file plus overrides; with `init_from`, the network config is that checkpoint's
    (only `refine_stage` may be switched on on top of it)."""
    cfg = load_train_config(TrainConfig, BaselineConfig, path, **overrides)
    if cfg.init_from:
        net_keys = {f.name for f in fields(BaselineConfig)} & {k for k, v in overrides.items() if v is not None}
        if net_keys - {"refine_stage"}:
            raise ValueError(
                f"init_from takes the network config of {cfg.init_from}: cannot also set "
                f"{sorted(net_keys - {'refine_stage'})}"
            )
        net = network_config_of(cfg.init_from)
        if overrides.get("refine_stage"):
            net = replace(net, refine_stage=True)
        cfg = replace(cfg, model=net)
    return cfg


def network_config_of(path: str | Path) -> BaselineConfig:
    """The network config of a baseline checkpoint, with a clear error for a missing or foreign file."""
    try:
        ckpt = load_checkpoint(path)
        return build(BaselineConfig, ckpt["config"])
    except (FileNotFoundError, ValueError, TypeError) as e:
        raise SystemExit(f"--init-from {path}: {e}") from e


def load_initial_weights(model: BaselineForecaster, state: dict[str, torch.Tensor]) -> None:
    """Load a checkpoint's weights; only the refinement stage may be missing from it (then it starts at zero
    offset, so the model starts exactly where the checkpoint was)."""
    missing, unexpected = model.load_state_dict(state, strict=False)
    bad = [k for k in missing if not k.startswith("refine.")]
    if bad or unexpected:
        raise ValueError(f"--init-from weights do not fit the network: missing {bad[:5]}, unexpected {unexpected[:5]}")


def freeze_all_but(model: nn.Module, prefix: str) -> None:
    """Only parameters whose name starts with `prefix` ("" = all) keep requires_grad."""
    chosen = 0
    for name, p in model.named_parameters():
        p.requires_grad_(name.startswith(prefix))
        chosen += p.requires_grad
    if not chosen:
        raise ValueError(f"train_only {prefix!r} matches no parameter of the network")


def run_model(
    model: nn.Module, batch: SceneBatch, with_embeddings: bool = False, device: torch.device | None = None
) -> tuple[torch.Tensor, ...]:
    """(modes, logits), or (modes, logits, per-mode embeddings (B, A, K, D)) with `with_embeddings`; inputs are
    moved to `device` (default: where they are, the CPU)."""
    t = to_torch(batch)
    feeds = [v.to(device) if device is not None else v for v in io_spec.BASELINE_CONTRACT.feeds(t).values()]
    if with_embeddings:
        return model.forward_with_embeddings(*feeds)  # type: ignore[operator, no-any-return]
    return model(*feeds)  # type: ignore[no-any-return]


@torch.no_grad()
def validate(model: nn.Module, batches: Any, device: torch.device | None = None) -> dict[str, float]:
    """minJoint* of the model's modes over `batches` (SceneBatch iterable)."""
    from model.metrics import Accumulator, score_batch

    was_training = model.training
    model.eval()
    acc = Accumulator()
    for batch in batches:
        modes, _ = run_model(model, batch, device=device)
        score_batch(acc, modes.cpu().numpy(), batch)
    model.train(was_training)
    return acc.result()


class BaselineTask:
    """The baseline's part of a training run (`model.harness.Task`)."""

    def __init__(self, cfg: TrainConfig, train: Any, val: Any, device: torch.device | None = None) -> None:
        """train, val: SceneDataset-like (len, [i], num_agents()); val may be None."""
        self.cfg, self.train, self.val = cfg, train, val
        self.device = device or torch.device("cpu")
        torch.manual_seed(cfg.seed)
        self.net = BaselineForecaster(cfg.model)
        self.lineage: list[dict[str, Any]] = []
        if cfg.init_from:
            init = load_checkpoint(cfg.init_from)
            load_initial_weights(self.net, init["state_dict"])
            self.lineage = lineage_of(init)
        freeze_all_but(self.net, cfg.train_only)
        self.net.to(self.device)

    def network_config(self) -> dict[str, Any]:
        return asdict(self.cfg.model)

    def rng_state(self) -> dict[str, Any]:
        return {}

    def set_rng_state(self, state: dict[str, Any]) -> None:
        pass

    def train_batches(self, epoch: int, d: Dist) -> list[np.ndarray]:
        return shard(batch_indices(self.train.num_agents(), self.cfg.batch_size, self.cfg.seed + epoch), d)

    def loss(self, model: nn.Module, idx: np.ndarray) -> tuple[torch.Tensor, int]:
        batch = collate([self.train[int(i)] for i in idx])
        modes, logits = run_model(model, batch, device=self.device)
        t = {k: v.to(self.device) for k, v in to_torch(batch).items() if k in ("fut_xy", "fut_mask", "agent_mask")}
        mask = t["fut_mask"] & t["agent_mask"][..., None]
        loss, _ = joint_wta_loss(
            modes,
            logits,
            t["fut_xy"],
            mask,
            final_weight=self.cfg.final_weight,
            final_reg_weight=self.cfg.final_reg_weight,
        )
        return loss, len(idx)

    def validate(self) -> dict[str, float]:
        from model.data.dataset import iter_batches

        if self.val is None:
            return {}
        return validate(self.net, iter_batches(self.val, 64, shuffle=False, seed=0), self.device)


def trainer(
    cfg: TrainConfig, out: Path, train: Any, val: Any, d: Dist | None = None, val_recordings: list[str] | None = None
) -> Harness:
    """The harness of one baseline run in `out` (weight decay on every trainable parameter)."""
    d = d or Dist()
    task = BaselineTask(cfg, train, val, d.device)
    # the lane attention's node keys/values get no gradient in some steps: DDP must not wait for them
    return Harness(
        task, cfg, out, d, best_meta={"val_recordings": list(val_recordings or [])}, find_unused_parameters=True
    )


def fit(cfg: TrainConfig, out: Path, train: Any, val: Any, val_recordings: list[str], resume: bool) -> Path:
    """Train (or resume) one baseline, in this process or in each of a torchrun group; returns the shippable
    checkpoint out/baseline.pt (the best epoch; written by rank 0)."""
    torch.set_num_threads(cfg.num_threads)
    d = init_distributed()
    try:
        h = trainer(cfg, out, train, val, d, val_recordings)
        if resume and h.resume() and d.main:
            print(f"resumed at epoch {h.epoch} step {h.step}")
        if d.main:
            print(f"train scenes {len(train)}, val scenes {len(val)}, {h.steps_per_epoch} steps/epoch per process")
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.json").write_text(json.dumps(asdict(cfg), indent=2))

        def keep_weights(h: Harness, _: dict[str, float]) -> None:
            if h.epoch > cfg.epochs - cfg.keep_epochs:
                h.save(f"epoch_{h.epoch}.pt", training=False)

        h.fit(on_epoch=keep_weights)
        if d.main:
            save_checkpoint(out / "baseline.pt", **shippable(load_checkpoint(out / "best.pt")))
            print(f"best val minJointFDE {h.best:.3f}; shippable checkpoint {out / 'baseline.pt'}")
        return out / "baseline.pt"
    finally:
        close_distributed(d)
