"""Batch functions the micro-batchers run on executor threads: collate -> onnxruntime -> per-scene outputs."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from service import metrics as m
from service.codec import SceneArrays, collate
from service.engine import Engine, OnnxModel


@dataclass(frozen=True)
class SceneOutput:
    """One scene's answer: refined/baseline (A, K, T, 2); probs (K,) or None; finite or not."""

    refined: np.ndarray
    baseline: np.ndarray | None
    probs: np.ndarray | None
    finite: bool


def _timed_run(model: OnnxModel, feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
    t0 = time.perf_counter()
    out = model.run(feeds)
    m.INFERENCE.labels(model.contract.name).observe(time.perf_counter() - t0)
    m.BATCH_SCENES.labels(model.contract.name).observe(feeds["agent_mask"].shape[0])
    m.BATCH_AGENTS.labels(model.contract.name).observe(int(feeds["agent_mask"].sum()))
    return out


def _finite_per_scene(model: str, x: np.ndarray, agent_mask: np.ndarray) -> np.ndarray:
    """(B,) bool: every real agent's output is finite; counts the non-finite scenes."""
    bad = ~np.isfinite(x.reshape(*agent_mask.shape, -1)).all(-1) & agent_mask
    bad_scene = bad.any(-1)
    if bad_scene.any():
        m.NONFINITE.labels(model).inc(int(bad_scene.sum()))
    finite: np.ndarray = ~bad_scene
    return finite


def _softmax(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(-1, keepdims=True)
    e = np.exp(z)
    probs: np.ndarray = e / e.sum(-1, keepdims=True)
    return probs


def refine_batch(engine: Engine, scenes: Sequence[SceneArrays]) -> list[SceneOutput]:
    feeds = collate(scenes)
    refined = _timed_run(engine.refiner, feeds)[0]
    ok = _finite_per_scene("refiner", refined, feeds["agent_mask"])
    return [SceneOutput(refined[i, : s.num_agents], None, None, bool(ok[i])) for i, s in enumerate(scenes)]


def predict_batch(engine: Engine, scenes: Sequence[SceneArrays]) -> list[SceneOutput]:
    feeds = collate(scenes)
    modes, logits = _timed_run(engine.baseline, feeds)
    ok_base = _finite_per_scene("baseline", modes, feeds["agent_mask"]) & np.isfinite(logits).all(-1)
    feeds["modes"] = np.where(np.isfinite(modes), modes, 0.0).astype(np.float32)
    refined = _timed_run(engine.refiner, feeds)[0]
    ok = ok_base & _finite_per_scene("refiner", refined, feeds["agent_mask"])
    probs = _softmax(logits)
    return [
        SceneOutput(refined[i, : s.num_agents], modes[i, : s.num_agents], probs[i], bool(ok[i]))
        for i, s in enumerate(scenes)
    ]
