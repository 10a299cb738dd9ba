"""Weight averaging of checkpoints from the end of one training run (same network config, same basin)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from torch import Tensor

from model.baseline.network import TRAINING_STATE


def average_state_dicts(states: Sequence[dict[str, Tensor]]) -> dict[str, Tensor]:
    """Element-wise mean of floating-point tensors; integer buffers are taken from the last state."""
    if not states:
        raise ValueError("nothing to average")
    keys = states[0].keys()
    for i, s in enumerate(states[1:], start=1):
        if s.keys() != keys:
            raise ValueError(f"state {i} has different parameters than state 0")
    out = {}
    for k in keys:
        ts = [s[k] for s in states]
        out[k] = torch.stack(ts).mean(0).to(ts[0].dtype) if ts[0].is_floating_point() else ts[-1].clone()
    return out


def average_checkpoints(paths: Sequence[Path], meta_from: Path) -> dict:
    """A shippable checkpoint: mean weights of `paths`, metadata (lineage, training config) of `meta_from`."""
    ckpts = [torch.load(p, map_location="cpu", weights_only=False) for p in paths]
    for p, c in zip(paths, ckpts, strict=True):
        if c.get("config") != ckpts[0].get("config"):
            raise ValueError(f"{p}: network config differs from {paths[0]}")
    meta = torch.load(meta_from, map_location="cpu", weights_only=False)
    if meta.get("config") != ckpts[0].get("config"):
        raise ValueError(f"{meta_from}: network config differs from the averaged checkpoints")
    keep = {k: v for k, v in meta.items() if k not in (*TRAINING_STATE, "val_metrics")}
    return {
        **keep,
        "state_dict": average_state_dicts([c["state_dict"] for c in ckpts]),
        "averaged_epochs": [c.get("epoch") for c in ckpts],
    }
