"""Masked multi-head cross-attention over a per-query neighbour axis (dense, ONNX-exportable)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

NEG_INF: float = -1e9


def masked_softmax(logits: Tensor, mask: Tensor, dim: int = -1) -> Tensor:
    """Softmax over `dim` restricted to `mask`; rows with no True entry give all-zero weights (no NaN)."""
    weights = torch.softmax(logits.masked_fill(~mask, NEG_INF), dim)
    return weights * mask.to(weights.dtype)


class NeighbourAttention(nn.Module):
    """Pre-norm block: x <- x + MHCA(LN(x), LN(kv)); x <- x + FFN(LN(x)).

    Every query has its own M keys/values (e.g. the neighbouring trajectories of one trajectory).
    A query with no valid neighbour receives a zero message, so only the residual path updates it.
    """

    def __init__(self, dim: int, heads: int, dropout: float = 0.0, ffn_mult: int = 4) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"dim {dim} is not divisible by heads {heads}")
        self.heads = heads
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(dim)
        self.q = nn.Linear(dim, dim)
        self.k = nn.Linear(dim, dim)
        self.v = nn.Linear(dim, dim)
        self.out = nn.Linear(dim, dim)
        self.attn_drop = nn.Dropout(dropout)
        self.drop = nn.Dropout(dropout)
        self.norm_ffn = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(
            nn.Linear(dim, ffn_mult * dim), nn.ReLU(), nn.Dropout(dropout), nn.Linear(ffn_mult * dim, dim)
        )
        # (D, H): 1 where channel d belongs to head h (contiguous blocks of D / H channels); a constant of the
        # exported graph, not part of the state dict
        channel = torch.arange(dim) // (dim // heads)
        self.register_buffer("heads_of", (channel.unsqueeze(-1) == torch.arange(heads)).float(), persistent=False)

    def forward(self, x: Tensor, kv: Tensor, mask: Tensor) -> Tensor:
        """x (..., D) queries; kv (..., M, D) per-query keys/values; mask (..., M) bool -> (..., D).

        Heads without reshapes: a constant (D, H) head-membership matrix sums each head's channels of q * k
        and spreads each head's weight back over its channels (two small MatMuls instead of dynamic-shape
        splits, which cost a handful of kernels each in onnxruntime)."""
        q = self.q(self.norm_q(x))  # (..., D)
        kv_n = self.norm_kv(kv)
        k, v = self.k(kv_n), self.v(kv_n)  # (..., M, D)
        heads = self.heads_of  # (D, H)
        scale = float(heads.shape[0] // self.heads) ** -0.5
        logits = torch.matmul(q.unsqueeze(-2) * k, heads * scale)  # (..., M, H)
        w = self.attn_drop(masked_softmax(logits, mask.unsqueeze(-1), dim=-2))
        msg = (torch.matmul(w, heads.transpose(0, 1)) * v).sum(-2)  # (..., D)
        x = x + self.drop(self.out(msg))
        return x + self.drop(self.ffn(self.norm_ffn(x)))
