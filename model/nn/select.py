"""Top-k selection with one tie rule in torch and in onnxruntime (dense, ONNX-exportable)."""

from __future__ import annotations

import torch
from torch import Tensor


def smallest_k(values: Tensor, k: int) -> tuple[Tensor, Tensor]:
    """The k smallest entries of the last axis, ascending, equal values in index order: (values, indices).

    Lanes that share end points tie exactly, and a scene's answer must not depend on how its tensors are
    padded or which runtime runs it. ONNX TopK puts the lower index first ("the element with the lower index
    will appear first"); `torch.topk` promises no order on ties, so eager torch uses a stable sort instead.
    """
    if torch.onnx.is_in_onnx_export():
        return torch.topk(values, k, dim=-1, largest=False, sorted=True)
    out = torch.sort(values, dim=-1, stable=True)
    return out.values[..., :k], out.indices[..., :k]
