"""The shipped ONNX models run with onnxruntime on `SceneBatch`es (used by evaluation and benchmarks)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from model import io_spec
from model.data.scene import SceneBatch

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"


class OnnxModel:
    """One exported model and its contract; `run(feeds)` returns the outputs by name."""

    def __init__(self, path: Path, contract: io_spec.ModelContract, threads: int = 2) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self.path, self.contract = Path(path), contract
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        names = [i.name for i in self.session.get_inputs()]
        expected = [t.name for t in contract.inputs]
        if names != expected:
            raise ValueError(f"{path}: inputs {names} do not match the {contract.name} contract {expected}")

    def run(self, feeds: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        inputs = {t.name: np.ascontiguousarray(feeds[t.name], dtype=t.dtype) for t in self.contract.inputs}
        outs = self.session.run(None, inputs)
        return {t.name: o for t, o in zip(self.contract.outputs, outs, strict=True)}


def baseline_modes(model: OnnxModel, batch: SceneBatch) -> np.ndarray:
    """(B, A, K, T, 2) baseline joint modes, scene frame."""
    return model.run(batch.as_dict())["modes"]


def refined_modes(model: OnnxModel, batch: SceneBatch, modes: np.ndarray) -> np.ndarray:
    """(B, A, K, T, 2) refined joint modes, scene frame."""
    return model.run({**batch.as_dict(), "modes": modes})["refined"]
