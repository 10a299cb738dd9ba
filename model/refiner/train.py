"""Refiner training on the shared harness (`model.harness`): its modes, batches, joint WTA Huber loss and
validation; the loop, AdamW + warm-up/cosine, DDP, checkpoints and resume are the harness's.

Run one process (`srefiner train-refiner --config model/configs/refiner.json`) or several with
`torchrun --nproc_per_node N -m tools.cli train-refiner ...` (gloo on CPU, nccl on GPU); batches are
sharded by rank. Outputs in `out_dir`: last.pt (resume state), best.pt (+ best_metrics.json; config.json at
the start) chosen by validation minJointFDE, log.jsonl (one JSON object per line).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from model import io_spec, metrics
from model.batching import batch_indices, chunks, subset_indices
from model.data import split
from model.data.dataset import SceneDataset
from model.data.interaction import default_data_root
from model.data.scene import SceneBatch, collate, hide_history
from model.harness import Dist, Harness, close_distributed, init_distributed, lineage_of, load_checkpoint, shard
from model.physics import predict_physics
from model.refiner.config import RefinerConfig, TrainConfig, config_to_dict, refiner_config_from_dict
from model.refiner.data import Predictions, gt_noise_modes, mirror_scenes, perturb_modes
from model.refiner.loss import distill_loss, refinement_loss
from model.refiner.network import SRefiner

INPUTS = io_spec.REFINER_CONTRACT.input_names  # the ONNX contract's input names, in order


class ModeSource:
    """Initial modes Y0 of a batch: cached baseline predictions, or a configured stand-in where missing."""

    def __init__(self, cfg: TrainConfig, recordings: list[str]) -> None:
        self.cfg = cfg
        self.preds = Predictions(cfg.pred_dir, recordings, missing_ok=cfg.fallback_modes != "none")
        self.mix = Predictions(cfg.mix_pred_dir, recordings) if cfg.mix_prob > 0 else None
        self.degraded = Predictions(cfg.degraded_pred_dir, recordings) if cfg.degraded_prob > 0 else None
        self.rng = np.random.default_rng(cfg.seed)

    def __call__(self, batch: SceneBatch, scene_ids: list[tuple[str, int]], augment: bool = False) -> np.ndarray:
        modes = self._modes(batch, scene_ids)
        for source, prob in ((self.mix, self.cfg.mix_prob), (self.degraded, self.cfg.degraded_prob)):
            if augment and source is not None:
                pick = self.rng.random(len(scene_ids)) < prob
                modes = np.where(pick[:, None, None, None, None], source.batch(scene_ids, batch.pose.shape[1]), modes)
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


def scene_batches(scenes: np.ndarray, counts: np.ndarray | None, batch_size: int, seed: int) -> list[np.ndarray]:
    """Scene indices per batch: with `counts` (agents per scene) similar agent counts together in a seeded
    random order (training); without, `scenes` in order (validation)."""
    if counts is None:
        return chunks(scenes, batch_size)
    return [scenes[b] for b in batch_indices(counts[scenes], batch_size, seed)]


def to_device(
    batch: SceneBatch, modes: np.ndarray, device: torch.device, embeds: np.ndarray | None = None
) -> dict[str, torch.Tensor]:
    arrays = {**batch.as_dict(), "modes": modes}
    keys = (*INPUTS, "fut_xy", "fut_mask", "scored")
    out = {k: torch.from_numpy(np.ascontiguousarray(arrays[k])).to(device) for k in keys}
    if embeds is not None:
        out["mode_embed"] = torch.from_numpy(embeds).to(device)
    return out


def run_net(net: nn.Module, x: dict[str, torch.Tensor], with_scale: bool = False) -> Any:
    """The refiner on a `to_device` dict (mode embeddings passed where present): every iteration's modes, plus
    the per-sample log-scale offsets with `with_scale` (`SRefiner.forward`)."""
    extra: dict[str, Any] = {"mode_embed": x["mode_embed"]} if "mode_embed" in x else {}
    if with_scale:
        extra["with_scale"] = True
    return net(*(x[k] for k in INPUTS), **extra)


def decays(name: str, p: nn.Parameter) -> bool:
    """Weight decay on weight matrices only (not on biases, norms, the iteration embedding or the loss scale)."""
    return p.dim() >= 2 and "iter_embed" not in name and "log_scale" not in name


ADDABLE_MODULES = ("embed_in", "scale_head")  # may be absent from an init checkpoint: last layer zeroed, output 0


def load_init_weights(net: SRefiner, state: dict[str, torch.Tensor]) -> None:
    """Load a refiner checkpoint's weights into `net`. A module of ADDABLE_MODULES that the checkpoint lacks
    (a context-only refiner fine-tuned into the embedding-aware `Predict` variant, or given a per-sample scale head)
    keeps its init with its last layer zeroed, so the network starts as exactly the checkpoint's refiner (and its
    loss scale); any other difference is an error."""
    try:
        missing, unexpected = net.load_state_dict(state, strict=False)
    except RuntimeError as e:  # shape mismatches
        raise ValueError(f"init_checkpoint does not fit this network: {e}") from e
    added = {k.split(".")[0] for k in missing}
    if unexpected or not added <= set(ADDABLE_MODULES):
        raise ValueError(
            f"init_checkpoint does not fit this network: missing {sorted(missing)}, unexpected {sorted(unexpected)}"
        )
    with torch.no_grad():
        for name in added:
            last = getattr(net, name)[-1]
            last.weight.zero_()
            last.bias.zero_()


def load_teacher(path: str, device: torch.device, student: RefinerConfig) -> SRefiner:
    """A trained refiner checkpoint as a frozen, eval-mode teacher for `distill_loss`; it must read what the
    student reads (K and T are fixed by the tensor contract; the forecaster's embeddings are not)."""
    state = load_checkpoint(path, device)
    cfg = refiner_config_from_dict(state["config"])
    if cfg.mode_embed_dim != student.mode_embed_dim:
        raise ValueError(
            f"teacher {path} reads mode embeddings of size {cfg.mode_embed_dim}, the student {student.mode_embed_dim}"
        )
    teacher = SRefiner(cfg).to(device)
    teacher.load_state_dict(state["state_dict"])
    teacher.eval()
    for p in teacher.parameters():
        p.requires_grad_(False)
    return teacher


class RefinerTask:
    """The refiner's part of a training run (`model.harness.Task`): network, batches, loss, validation."""

    def __init__(
        self, cfg: TrainConfig, train_ds: SceneDataset, val_ds: SceneDataset | None, device: torch.device
    ) -> None:
        self.cfg, self.device = cfg, device
        self.train_ds, self.val_ds = train_ds, val_ds
        self.train_scenes = subset_indices(len(train_ds), cfg.max_train_scenes, cfg.seed)
        self.agent_counts = train_ds.num_agents()
        self.modes = ModeSource(cfg, train_ds.recordings + (val_ds.recordings if val_ds else []))
        torch.manual_seed(cfg.seed)
        self.net = SRefiner(cfg.model).to(device)
        self.lineage: list[dict[str, Any]] = []
        self.teacher = load_teacher(cfg.teacher_checkpoint, device, cfg.model) if cfg.teacher_checkpoint else None
        if cfg.init_checkpoint:
            init = load_checkpoint(cfg.init_checkpoint, device)
            load_init_weights(self.net, init["state_dict"])
            self.lineage = lineage_of(init)

    def network_config(self) -> dict[str, Any]:
        return config_to_dict(self.cfg.model)

    def rng_state(self) -> dict[str, Any]:
        return {"numpy": self.modes.rng.bit_generator.state}

    def set_rng_state(self, state: dict[str, Any]) -> None:
        self.modes.rng.bit_generator.state = state["numpy"]

    def train_batches(self, epoch: int, d: Dist) -> list[np.ndarray]:
        cfg = self.cfg
        return shard(scene_batches(self.train_scenes, self.agent_counts, cfg.batch_size, cfg.seed + epoch), d)

    def loss(self, model: nn.Module, idx: np.ndarray) -> tuple[torch.Tensor, int]:
        cfg = self.cfg
        batch, modes, emb = self.prepare(self.train_ds, idx, augment=True)
        x = to_device(batch, modes, self.device, emb)
        out, sample_scale = run_net(model, x, True) if cfg.model.scale_head else (run_net(model, x), None)
        loss = refinement_loss(
            out,
            x["fut_xy"],
            x["fut_mask"],
            x["agent_mask"],
            x["scored"],
            cfg.huber_beta,
            cfg.regress == "scored",
            cfg.final_weight,
            self.net.log_scale if cfg.loss == "laplace" else None,
            cfg.loss == "distance",
            cfg.huber_mix,
            sample_scale,
            cfg.marginal_weight,
        )
        if self.teacher is not None:
            with torch.no_grad():
                target = run_net(self.teacher, x)[-1]
            loss = loss + cfg.distill_weight * distill_loss(out[-1], target, x["agent_mask"])
        return loss, len(batch.pose)

    def batches(
        self, ds: SceneDataset, idx: list[np.ndarray], augment: bool = False
    ) -> Iterator[tuple[SceneBatch, np.ndarray, np.ndarray | None]]:
        """`prepare` per index array."""
        for b in idx:
            yield self.prepare(ds, b, augment)

    def prepare(
        self, ds: SceneDataset, idx: np.ndarray, augment: bool = False
    ) -> tuple[SceneBatch, np.ndarray, np.ndarray | None]:
        """(batch, modes, per-mode embeddings or None) of the scenes `idx`; `augment`: training perturbations."""
        ids = [ds.scene_id(int(i)) for i in idx]
        batch = collate([ds[int(i)] for i in idx])
        if augment and self.cfg.history_dropout > 0:
            hide = self.modes.rng.random(batch.agent_mask.shape) < self.cfg.history_dropout
            batch = hide_history(batch, hide)
        emb = self.modes.preds.embeds(ids, batch.pose.shape[1]) if self.cfg.model.mode_embed_dim > 0 else None
        modes = self.modes(batch, ids, augment)
        if augment and self.cfg.mirror_prob > 0:
            batch, modes = mirror_scenes(batch, modes, self.cfg.mirror_prob, self.modes.rng)
        return batch, modes, emb

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """minJoint* of the refined and of the input modes on the validation scenes."""
        if self.val_ds is None:
            return {}
        was_training = self.net.training
        self.net.eval()
        scenes = subset_indices(len(self.val_ds), self.cfg.max_val_scenes, 0)
        idx = scene_batches(scenes, None, self.cfg.batch_size, 0)
        sources = {"": None, "physics_": predict_physics} if self.cfg.val_physics else {"": None}
        acc = {p: (metrics.Accumulator(), metrics.Accumulator()) for p in sources}
        for batch, cached, emb in self.batches(self.val_ds, idx):
            for prefix, forecaster in sources.items():
                modes = cached if forecaster is None else forecaster(batch.hist_xy, batch.hist_mask, batch.pose)
                x = to_device(batch, modes, self.device, emb)
                pred = run_net(self.net, x)[-1].cpu().numpy()
                metrics.score_batch(acc[prefix][0], pred, batch)  # padded agents are never scored
                metrics.score_batch(acc[prefix][1], modes, batch)
        self.net.train(was_training)
        out: dict[str, float] = {}
        for prefix, (refined, given) in acc.items():
            out.update({f"{prefix}{k}": v for k, v in refined.result().items()})
            out.update({f"{prefix}input_{k}": v for k, v in given.result().items()})
        return out


def trainer(cfg: TrainConfig, d: Dist, train_ds: SceneDataset, val_ds: SceneDataset | None) -> Harness:
    """The harness of one refiner run in cfg.out_dir."""
    task = RefinerTask(cfg, train_ds, val_ds, d.device)
    return Harness(task, cfg, Path(cfg.out_dir), d, decays=decays)


def _write_best(h: Harness, best: dict[str, float]) -> None:
    (h.out / "best_metrics.json").write_text(json.dumps(best, indent=2))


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
        h = trainer(cfg, d, train_ds, val_ds)
        if resume and h.resume() and d.main:
            tqdm.write(f"resumed from epoch {h.epoch} step {h.step}")
        if d.main:
            (Path(cfg.out_dir)).mkdir(parents=True, exist_ok=True)
            (Path(cfg.out_dir) / "config.json").write_text(json.dumps(config_to_dict(cfg), indent=2))
        return h.fit(on_best=_write_best)
    finally:
        close_distributed(d)
