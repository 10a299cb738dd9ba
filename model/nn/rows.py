"""Row-wise application of a function to the last axis of a tensor, shaped for onnxruntime."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor


def leading_sizes(x: Tensor) -> Tensor:
    """x (..., C) -> int64 (x.dim() - 1,) its leading sizes as a tensor (a Shape and a Slice when exported), to be
    passed as `on_rows(..., lead=)` for every tensor with the same leading sizes: the exported graph then computes
    them once, and the reshapes back to the same width share one target shape."""
    return torch._shape_as_tensor(x)[:-1]


def on_rows(fn: Callable[[Tensor], Tensor], x: Tensor, lead: Tensor | None = None) -> Tensor:
    """fn applied to x (..., C) flattened to one (N, C) matrix of rows, the result reshaped to (..., C').

    fn must map rows to rows (Linear, LayerNorm, ReLU, MLPs). The same values as fn(x); in an exported graph
    every Linear of fn is then a 2-D MatMul + Add, which the simplifier fuses into one Gemm, where on a rank >= 3
    input the bias is a second pass over the result (8 % of the refiner's time at 64 agents, whose pair MLPs
    have K x A x A rows). Exported as one Flatten, the leading sizes (Shape and Slice, unless `lead` gives them),
    a Concat with the output width and a Reshape; the sizes are read as a tensor: Python ints from x.shape can
    be traced as constants. Needs the TorchScript exporter (the one `model.export` uses). lead: `leading_sizes`
    of a tensor with x's leading sizes (computed once for several calls); None = x's own. A lead of another rank
    is a ValueError (the same element count would otherwise reshape silently to the wrong shape).
    """
    if x.dim() <= 2:
        return fn(x)
    if lead is not None and lead.shape[0] != x.dim() - 1:
        raise ValueError(f"lead has {lead.shape[0]} sizes for a rank-{x.dim()} input (want {x.dim() - 1})")
    out = fn(x.flatten(0, -2))
    shape = torch.cat([leading_sizes(x) if lead is None else lead, torch._shape_as_tensor(out)[-1:]])
    return torch._reshape_from_tensor(out, shape)
