"""SceneBatch (numpy) -> torch tensors named as in the ONNX contract."""

from __future__ import annotations

import torch

from model import io_spec
from model.data.scene import SceneBatch

BASELINE_INPUTS: tuple[str, ...] = tuple(t.name for t in io_spec.BASELINE_CONTRACT.inputs)
REFINER_INPUTS: tuple[str, ...] = tuple(t.name for t in io_spec.REFINER_CONTRACT.inputs)


def to_torch(batch: SceneBatch) -> dict[str, torch.Tensor]:
    """Every array of the batch as a tensor (float64 origin stays float64)."""
    return {k: torch.from_numpy(v) for k, v in batch.as_dict().items()}
