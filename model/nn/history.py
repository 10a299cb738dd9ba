"""Observed-history encoder shared by the baseline and the refiner (dense, masked, ONNX-exportable)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from model import io_spec
from model.nn.embedding import MLP
from model.nn.geometry import rotate_inv, rotation


class HistoryEncoder(nn.Module):
    """Observed states in the agent's own frame -> one feature per agent.

    Per step: position and finite-difference velocity in the frame of the agent's present pose, and the
    validity flag. Invalid steps contribute zeros (and a velocity needs both of its steps), so the feature of
    an agent depends only on its valid steps; an agent with only the present step valid gets the feature of
    "no history". Invariant to rotating and translating the scene.
    """

    def __init__(self, width: int, steps: int = io_spec.HIST_STEPS) -> None:
        super().__init__()
        self.mlp = MLP((steps * 5, width, width))

    def forward(self, hist_xy: Tensor, hist_mask: Tensor, pose: Tensor) -> Tensor:
        """hist_xy (B, A, H, 2) scene frame, hist_mask (B, A, H) bool, pose (B, A, 3) -> (B, A, D)."""
        m = hist_mask.unsqueeze(-1).to(hist_xy.dtype)
        rot = rotation(pose[..., 2])[:, :, None]  # (B, A, 1, ROTATION_DIM)
        local = rotate_inv(hist_xy - pose[:, :, None, :2], rot) * m
        vel = (local[:, :, 1:] - local[:, :, :-1]) / io_spec.DT * m[:, :, 1:] * m[:, :, :-1]
        vel = torch.cat([vel[:, :, :1] * 0, vel], dim=2)
        return self.mlp(torch.cat([local, vel, m], dim=-1).flatten(2))
