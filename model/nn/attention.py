"""Masked multi-head cross-attention over a per-query neighbour axis (dense, ONNX-exportable)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from model.nn.rows import on_rows

NEG_INF: float = -1e9
# logits more than this below their row's maximum are raised to it before the softmax: exp(-50) ~ 2e-22 is a
# normal float, whereas exp(-1e9 - max) underflows through the subnormal range, where every floating-point
# operation is ~5x slower on x86 (onnxruntime's Softmax over a (6, 8, 10, 10) tensor with half of it masked:
# 58 us against 12 us). Weights change by < 1e-21, far below float32 resolution.
SOFTMAX_FLOOR: float = 50.0


def floored_logits(logits: Tensor, mask: Tensor, dim: int = -1) -> Tensor:
    """Masked entries set to NEG_INF, then every entry raised to at least its row's maximum - SOFTMAX_FLOOR, so
    that exp(x - row max) stays a normal float (>= exp(-SOFTMAX_FLOOR))."""
    filled = logits.masked_fill(~mask, NEG_INF)
    return torch.maximum(filled, filled.amax(dim, keepdim=True) - SOFTMAX_FLOOR)


def masked_softmax(logits: Tensor, mask: Tensor, dim: int = -1) -> Tensor:
    """Softmax over `dim` restricted to `mask`; rows with no True entry give all-zero weights (no NaN)."""
    weights = torch.softmax(floored_logits(logits, mask, dim), dim)
    return weights * mask.to(weights.dtype)


class _Block(nn.Module):
    """What both attention blocks share: q/k/v/out projections, the feed-forward half and the (D, H) constant
    head-membership matrix (1 where channel d belongs to head h, contiguous blocks of D / H channels; a constant
    of the exported graph, not part of the state dict)."""

    def __init__(self, dim: int, heads: int, dropout: float, ffn_mult: int, pair: bool = False) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"dim {dim} is not divisible by heads {heads}")
        self.heads = heads
        self.q = nn.Linear(dim, dim)
        self.k = nn.Linear(dim, dim)
        self.v = nn.Linear(dim, dim)
        if pair:  # pair feature -> [e_ij (D), b_ij (H)] (EdgeBiasSelfAttention)
            self.pair = nn.Linear(dim, dim + heads)
        self.out = nn.Linear(dim, dim)
        self.attn_drop = nn.Dropout(dropout)
        self.drop = nn.Dropout(dropout)
        self.norm_ffn = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(
            nn.Linear(dim, ffn_mult * dim), nn.ReLU(), nn.Dropout(dropout), nn.Linear(ffn_mult * dim, dim)
        )
        channel = torch.arange(dim) // (dim // heads)
        self.register_buffer("heads_of", (channel.unsqueeze(-1) == torch.arange(heads)).float(), persistent=False)

    @property
    def scale(self) -> float:
        return float(self.heads_of.shape[0] // self.heads) ** -0.5

    def _update(self, x: Tensor, msg: Tensor) -> Tensor:
        """x <- x + out(msg); x <- x + FFN(LN(x))."""
        x = x + self.drop(self.out(msg))
        return x + self.drop(self.ffn(self.norm_ffn(x)))


class NeighbourAttention(_Block):
    """Pre-norm block: x <- x + MHCA(LN(x), LN(kv)); x <- x + FFN(LN(x)).

    Every query has its own M keys/values (e.g. the neighbouring trajectories of one trajectory).
    A query with no valid neighbour receives a zero message, so only the residual path updates it.
    """

    def __init__(self, dim: int, heads: int, dropout: float = 0.0, ffn_mult: int = 4) -> None:
        super().__init__(dim, heads, dropout, ffn_mult)
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(dim)

    def forward(self, x: Tensor, kv: Tensor, mask: Tensor) -> Tensor:
        """x (..., D) queries; kv (..., M, D) per-query keys/values (leading axes broadcastable against x's, e.g.
        one set of lanes for all modes of an agent); mask (..., M) bool -> (..., D).

        Heads without reshapes: the head-membership matrix sums each head's channels of q * k and spreads each
        head's weight back over its channels (two small MatMuls instead of dynamic-shape splits, which cost a
        handful of kernels each in onnxruntime)."""
        q = self.q(self.norm_q(x))  # (..., D)
        kv_n = self.norm_kv(kv)
        k, v = self.k(kv_n), self.v(kv_n)  # (..., M, D)
        heads = self.heads_of  # (D, H)
        logits = torch.matmul(q.unsqueeze(-2) * k, heads * self.scale)  # (..., M, H)
        w = self.attn_drop(masked_softmax(logits, mask.unsqueeze(-1), dim=-2))
        msg = (torch.matmul(w, heads.transpose(0, 1)) * v).sum(-2)  # (..., D)
        return self._update(x, msg)


class EdgeBiasSelfAttention(_Block):
    """Pre-norm self-attention of N tokens with pair terms, decomposed so that no (N, N, D) tensor is normalised
    or projected per layer:

        logit_ij^h = q_i^h . k_j^h / sqrt(D / H) + b_ij^h,   msg_i = sum_j w_ij (v_j + e_ij)

    with q, k, v from LN(x) (N rows) and the pair terms (b: per-head bias, e: value offset) from one projection
    of a pair feature that the caller computes once (e.g. per topology). x <- x + out(msg); x <- x + FFN(LN(x)).
    Heads without reshapes: the head-membership matrix masks each head's channels (MatMuls over D instead of
    D / H, no dynamic-shape splits).
    """

    def __init__(self, dim: int, heads: int, dropout: float = 0.0, ffn_mult: int = 4) -> None:
        super().__init__(dim, heads, dropout, ffn_mult, pair=True)
        self.norm = nn.LayerNorm(dim)

    def pair_terms(
        self, pair: Tensor, after: nn.Linear | None = None, lead: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """pair (..., N, N, D) or broadcastable -> (bias (..., H, N, N), value offsets (..., N, N, D)).

        after: the pair feature is after(pair), the last Linear of the caller's pair MLP (no nonlinearity between
        the two): folded into this projection, W_p (W_a h + b_a) + b_p = (W_p W_a) h + (W_p b_a + b_p), one product
        per pair row fewer (constants of the exported graph; the same function, rounded in another order).
        lead: pair's leading sizes if the caller has them (`model.nn.rows.leading_sizes`)."""
        w, b, d = self.pair.weight, self.pair.bias, self.pair.weight.shape[0] - self.heads
        if after is not None:
            w, b = w @ after.weight, w @ after.bias + b
        # two products with row blocks of the one weight (constants of the exported graph), not one product
        # sliced: slicing the (..., N, N, D + H) result would copy it
        bias = on_rows(lambda r: nn.functional.linear(r, w[d:], b[d:]), pair, lead)
        n = bias.dim()
        values = on_rows(lambda r: nn.functional.linear(r, w[:d], b[:d]), pair, lead)
        return bias.permute(*range(n - 3), n - 1, n - 3, n - 2), values

    def forward(self, x: Tensor, bias: Tensor, values: Tensor, mask: Tensor) -> Tensor:
        """x (..., N, D); bias (..., H, N, N) and values (..., N, N, D) from `pair_terms`; mask (..., N, N) bool
        (query i, key j) -> (..., N, D). A query with no valid key gets a zero message."""
        heads = self.heads_of.transpose(0, 1)  # (H, D)
        h = self.norm(x)
        q, k, v = self.q(h), self.k(h), self.v(h)  # (..., N, D)
        qh = q.unsqueeze(-3) * (heads * self.scale).unsqueeze(-2)  # (..., H, N, D): each head's channels of q
        logits = torch.matmul(qh, k.unsqueeze(-3).transpose(-1, -2)) + bias  # (..., H, i, j)
        w = self.attn_drop(masked_softmax(logits, mask.unsqueeze(-3), dim=-1))
        node = torch.matmul(w, v.unsqueeze(-3))  # (..., H, i, D)
        edge = torch.matmul(w.transpose(-3, -2), values)  # (..., i, H, j) @ (..., i, j, D) -> (..., i, H, D)
        msg = (node * heads.unsqueeze(-2)).sum(-3) + (edge * heads).sum(-2)  # (..., N, D)
        return self._update(x, msg)
