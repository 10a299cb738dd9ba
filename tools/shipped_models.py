"""The shipped ONNX models (`service.engine.OnnxModel`, contract- and sha256-checked) run on `SceneBatch`es:
used by `srefiner evaluate`, `srefiner plot` and the client commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from model import io_spec
from model.data.scene import SceneBatch
from service.engine import OnnxModel


def load_baseline(model_dir: Path, threads: int = 1) -> OnnxModel:
    """model_dir/baseline.onnx + its sidecar; `threads` intra-op threads."""
    return OnnxModel(Path(model_dir), io_spec.BASELINE_CONTRACT, threads, 1)


def load_refiner(model_dir: Path, threads: int = 1) -> OnnxModel | None:
    """model_dir/refiner.onnx + its sidecar, or None when the directory holds no refiner."""
    if not (Path(model_dir) / f"{io_spec.REFINER_CONTRACT.name}.onnx").exists():
        return None
    return OnnxModel(Path(model_dir), io_spec.REFINER_CONTRACT, threads, 1)


def baseline_outputs(model: OnnxModel, batch: SceneBatch) -> tuple[np.ndarray, np.ndarray]:
    """(B, A, K, T, 2) baseline joint modes, scene frame, and (B, K) mode logits."""
    modes, logits = model.run(batch.as_dict())
    return modes, logits


def baseline_modes(model: OnnxModel, batch: SceneBatch) -> np.ndarray:
    """(B, A, K, T, 2) baseline joint modes, scene frame."""
    return baseline_outputs(model, batch)[0]


def refined_modes(model: OnnxModel, batch: SceneBatch, modes: np.ndarray) -> np.ndarray:
    """(B, A, K, T, 2) refined joint modes, scene frame."""
    return model.run({**batch.as_dict(), "modes": modes})[0]
