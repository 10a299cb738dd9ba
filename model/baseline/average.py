"""Weight averaging of checkpoints from the end of one training run (same network config, same basin)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from model.harness import load_checkpoint, shippable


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


def average_checkpoints(paths: Sequence[Path], meta_from: Path) -> dict[str, Any]:
    """A shippable checkpoint: mean weights of `paths`, metadata (lineage, training config) of `meta_from`."""
    ckpts = [load_checkpoint(p) for p in paths]
    for p, c in zip(paths, ckpts, strict=True):
        if c["config"] != ckpts[0]["config"]:
            raise ValueError(f"{p}: network config differs from {paths[0]}")
    meta = load_checkpoint(meta_from)
    if meta["config"] != ckpts[0]["config"]:
        raise ValueError(f"{meta_from}: network config differs from the averaged checkpoints")
    keep = {k: v for k, v in shippable(meta)["meta"].items() if k != "val_metrics"}
    return {
        "config": ckpts[0]["config"],
        "state_dict": average_state_dicts([c["state_dict"] for c in ckpts]),
        "meta": {**keep, "averaged_epochs": [c["meta"].get("epoch") for c in ckpts]},
    }
