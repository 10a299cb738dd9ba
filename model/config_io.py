"""Frozen-dataclass configs from JSON files plus command-line overrides (`--set KEY=VALUE`), for every model.

A training config is a TrainConfig dataclass whose field `model` holds the network's config dataclass; a JSON file
{"model": {...}, ...} gives any subset of the fields (the rest keep their defaults).
"""

from __future__ import annotations

import json
from dataclasses import fields, replace
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


def build(cls: type[T], values: dict[str, Any]) -> T:
    """cls(**values), with unknown keys named in the error."""
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = set(values) - known
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys: {sorted(unknown)}")
    return cls(**values)


def load_train_config(
    train_cls: type[T], model_cls: type, path: str | Path, removed: tuple[str, ...] = (), **overrides: Any
) -> T:
    """Read a `train_cls` JSON ({"model": {...}, ...}); non-None overrides replace top-level or model keys
    (a key of both goes to the top level). `removed`: top-level keys of earlier versions, ignored (so the
    config.json of an earlier run still loads)."""
    raw = {k: v for k, v in json.loads(Path(path).read_text()).items() if k not in removed}
    model = build(model_cls, raw.pop("model", {}))
    cfg = build(train_cls, {**raw, "model": model})
    top_keys = {f.name for f in fields(train_cls)}  # type: ignore[arg-type]
    model_keys = {f.name for f in fields(model_cls)}
    unknown = set(overrides) - model_keys - top_keys
    if unknown:
        raise ValueError(f"unknown {train_cls.__name__}/{model_cls.__name__} keys: {sorted(unknown)}")
    top = {k: v for k, v in overrides.items() if v is not None and k in top_keys}
    sub = {k: v for k, v in overrides.items() if v is not None and k in model_keys and k not in top_keys}
    return replace(cfg, **top, model=replace(cfg.model, **sub))  # type: ignore[type-var]
