"""MLPs (run on rows, `model.nn.rows.on_rows`) and Fourier positional encodings."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from model.nn.rows import on_rows


class MLP(nn.Sequential):
    """Linear -> [LayerNorm] -> ReLU, repeated; the last layer is a plain Linear.

    Args:
        dims: layer widths, input first, e.g. (11, 64, 64, 64) is a 3-layer MLP.
        norm: LayerNorm after every hidden Linear (keeps raw metric inputs well scaled).
    """

    def __init__(self, dims: tuple[int, ...], norm: bool = True) -> None:
        layers: list[nn.Module] = []
        for i, (d_in, d_out) in enumerate(zip(dims[:-1], dims[1:], strict=True)):
            layers.append(nn.Linear(d_in, d_out))
            if i < len(dims) - 2:
                if norm:
                    layers.append(nn.LayerNorm(d_out))
                layers.append(nn.ReLU())
        super().__init__(*layers)

    def forward(self, x: Tensor, lead: Tensor | None = None) -> Tensor:
        """(..., dims[0]) -> (..., dims[-1]), computed on the rows as one 2-D matrix (`on_rows`; lead: x's leading
        sizes if the caller has them, `model.nn.rows.leading_sizes`)."""
        return on_rows(super().forward, x, lead)

    def hidden(self, x: Tensor, lead: Tensor | None = None) -> Tensor:
        """(..., dims[0]) -> (..., dims[-2]): every layer but the last Linear, on rows, for a caller that folds
        that Linear into its own next product (`EdgeBiasSelfAttention.pair_terms`); lead as in `forward`."""

        def run(r: Tensor) -> Tensor:
            for layer in list(self)[:-1]:
                r = layer(r)
            return r

        return on_rows(run, x, lead)

    @property
    def last(self) -> nn.Linear:
        """The last Linear (what `hidden` leaves out)."""
        layer = self[-1]
        assert isinstance(layer, nn.Linear)
        return layer

    def after_first(self, h: Tensor) -> Tensor:
        """The layers after the first Linear on its output h (..., dims[1]) -> (..., dims[-1]), for a first layer
        computed another way; call it on rows (`on_rows`) as forward does."""
        for layer in list(self)[1:]:
            h = layer(h)
        return h


class FourierEmbedding(nn.Module):
    """Per-coordinate Fourier features [x / max_period, sin(2 pi f x), cos(2 pi f x)], octave frequencies.

    Args:
        num_freqs: frequencies per coordinate, 1 / max_period * 2^j for j < num_freqs.
        max_period: longest period in input units (metres).
        in_features: C, the input width, when `linear` is used (which checks it).
    """

    def __init__(self, num_freqs: int = 6, max_period: float = 128.0, in_features: int = 0) -> None:
        super().__init__()
        freqs = 2.0 * math.pi * (2.0 ** torch.arange(num_freqs, dtype=torch.float32)) / max_period
        self.register_buffer("freqs", freqs, persistent=False)
        self.in_features = in_features
        self.max_period = max_period

    @property
    def expansion(self) -> int:
        """Output features per input coordinate."""
        return 1 + 2 * int(self.freqs.shape[0])

    def forward(self, x: Tensor) -> Tensor:
        """(..., C) -> (..., C * expansion): the features' definition (`linear` computes a Linear of them)."""
        phase = x.unsqueeze(-1) * self.freqs
        feats = torch.cat([x.unsqueeze(-1) / self.max_period, torch.sin(phase), torch.cos(phase)], -1)
        return feats.flatten(-2)

    def linear(self, x: Tensor, layer: nn.Linear) -> Tensor:
        """layer(self(x)) without the (..., C * expansion) feature tensor: (..., C) -> (..., out).

        The phases are laid out frequency-major, (..., n, C) flattened: one multiply broadcast over a middle axis
        whose inner span is C (a broadcast over a trailing axis of n is slow in onnxruntime, and a MatMul with
        kron(I_C, freqs) costs C times the products). The layer's weight columns are regrouped to match
        (constants in an exported graph), so three products replace the Concat and the wide one. The same
        products as layer(self(x)), summed in another order."""
        if self.in_features != x.shape[-1]:
            raise ValueError(f"FourierEmbedding.linear needs in_features={x.shape[-1]} at construction")
        if layer.in_features != x.shape[-1] * self.expansion:
            raise ValueError(f"layer reads {layer.in_features} features, not {x.shape[-1]} x {self.expansion}")
        n = int(self.freqs.shape[0])
        w = layer.weight.unflatten(1, (-1, self.expansion))  # (out, C, 1 + 2 n), columns of self(x) per coordinate
        # x_c * f_j, each one float product as in forward (TF32 or autocast would round x here, ~0.1 rad at 150 m)
        phase = (x.unsqueeze(-2) * self.freqs.unsqueeze(-1)).flatten(-2)  # (..., n * C), frequency-major
        sin_w = w[..., 1 : 1 + n].transpose(1, 2).flatten(1)  # (out, n * C), frequency-major like phase
        cos_w = w[..., 1 + n :].transpose(1, 2).flatten(1)
        out = nn.functional.linear(x, w[..., 0] / self.max_period, layer.bias)  # a Gemm on rows
        return out + torch.sin(phase) @ sin_w.T + torch.cos(phase) @ cos_w.T
