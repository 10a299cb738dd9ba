"""MLPs and Fourier positional encodings."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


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


class FourierEmbedding(nn.Module):
    """Per-coordinate Fourier features [x / max_period, sin(2 pi f x), cos(2 pi f x)], octave frequencies.

    Args:
        num_freqs: frequencies per coordinate, 1 / max_period * 2^j for j < num_freqs.
        max_period: longest period in input units (metres).
    """

    def __init__(self, num_freqs: int = 6, max_period: float = 128.0) -> None:
        super().__init__()
        freqs = 2.0 * math.pi * (2.0 ** torch.arange(num_freqs, dtype=torch.float32)) / max_period
        self.register_buffer("freqs", freqs, persistent=False)
        self.max_period = max_period

    @property
    def expansion(self) -> int:
        """Output features per input coordinate."""
        return 1 + 2 * int(self.freqs.shape[0])

    def forward(self, x: Tensor) -> Tensor:
        """(..., C) -> (..., C * expansion)."""
        phase = x.unsqueeze(-1) * self.freqs
        feats = torch.cat([x.unsqueeze(-1) / self.max_period, torch.sin(phase), torch.cos(phase)], -1)
        return feats.flatten(-2)
