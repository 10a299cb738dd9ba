"""onnxruntime sessions for the baseline and the refiner, checked against model.io_spec at load."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from model import io_spec
from model.io_spec import ModelContract, sha256_file
from service.errors import ContractError

_ORT_TYPES = {"float32": "tensor(float)", "bool": "tensor(bool)"}


@dataclass(frozen=True)
class ModelMeta:
    """Provenance from the sidecar JSON (the sha256 is recomputed from the file served)."""

    name: str
    version: str
    sha256: str
    sidecar: dict[str, Any]


def check_contract(sess: ort.InferenceSession, contract: ModelContract) -> None:
    """Raise ContractError unless the session's I/O match the contract (names, dtypes, ranks, dims)."""
    for kind, got, want in (
        ("input", sess.get_inputs(), contract.inputs),
        ("output", sess.get_outputs(), contract.outputs),
    ):
        if [g.name for g in got] != [w.name for w in want]:
            raise ContractError(f"{contract.name}: {kind} names {[g.name for g in got]} != {[w.name for w in want]}")
        for g, w in zip(got, want, strict=True):
            if g.type != _ORT_TYPES[w.dtype]:
                raise ContractError(f"{contract.name}: {kind} {w.name} has type {g.type}, want {w.dtype}")
            if len(g.shape) != len(w.axes):
                raise ContractError(f"{contract.name}: {kind} {w.name} has rank {len(g.shape)}, want {len(w.axes)}")
            for dim, axis in zip(g.shape, w.axes, strict=True):
                if isinstance(axis, int) and dim != axis:
                    raise ContractError(f"{contract.name}: {kind} {w.name} shape {g.shape} != {w.axes}")


class OnnxModel:
    """One contract-checked InferenceSession; `run` is thread-safe and releases the GIL."""

    def __init__(self, model_dir: Path, contract: ModelContract, intra: int, inter: int) -> None:
        onnx_path = Path(model_dir) / f"{contract.name}.onnx"
        side_path = onnx_path.with_suffix(".json")
        if not onnx_path.is_file() or not side_path.is_file():
            raise ContractError(f"{contract.name}: need {onnx_path} and {side_path}")
        sidecar = json.loads(side_path.read_text())
        digest = sha256_file(onnx_path)
        if sidecar.get("sha256") != digest:
            raise ContractError(f"{contract.name}: sidecar sha256 {sidecar.get('sha256')} != file {digest}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = intra
        opts.inter_op_num_threads = inter
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
        check_contract(self.session, contract)
        self.contract, self.path = contract, onnx_path
        self.meta = ModelMeta(contract.name, str(sidecar.get("version", "unknown")), digest, sidecar)
        self._out = [t.name for t in contract.outputs]

    def run(self, feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        outs: list[np.ndarray] = self.session.run(self._out, self.contract.feeds(feeds))
        return outs


@dataclass
class Engine:
    """Both models plus the warm-up used before readiness turns SERVING."""

    baseline: OnnxModel
    refiner: OnnxModel

    @classmethod
    def load(cls, model_dir: Path, intra: int, inter: int) -> Engine:
        return cls(
            OnnxModel(model_dir, io_spec.BASELINE_CONTRACT, intra, inter),
            OnnxModel(model_dir, io_spec.REFINER_CONTRACT, intra, inter),
        )

    def warm_up(
        self, shapes: tuple[tuple[int, int], ...] = ((1, 8), (8, 8), (1, 32), (8, 32), (1, io_spec.MAX_AGENTS))
    ) -> None:
        """Run every model on zero-valued inputs of a few (scenes, agents) shapes (allocations, kernels)."""
        for b, a in shapes:
            for model in (self.baseline, self.refiner):
                model.run(zero_feeds(model.contract, b, a, 16))


def zero_feeds(contract: ModelContract, scenes: int, agents: int, lanes: int) -> dict[str, np.ndarray]:
    """Contract-shaped inputs: zeros, all masks True."""
    sizes = {"B": scenes, "A": agents, "L": lanes}
    out = {}
    for t in contract.inputs:
        shape = tuple(sizes[a] if isinstance(a, str) else a for a in t.axes)
        out[t.name] = np.ones(shape, bool) if t.dtype == "bool" else np.zeros(shape, np.float32)
    return out
