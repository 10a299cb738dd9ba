"""SceneBatch (numpy) -> torch tensors named as in the ONNX contract (pick a model's with `contract.feeds`)."""

from __future__ import annotations

import torch

from model.data.scene import SceneBatch


def to_torch(batch: SceneBatch) -> dict[str, torch.Tensor]:
    """Every array of the batch as a tensor (float64 origin stays float64)."""
    return {k: torch.from_numpy(v) for k, v in batch.as_dict().items()}
