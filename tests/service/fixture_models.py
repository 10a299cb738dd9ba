"""Tiny contract-shaped torch modules exported to ONNX for tests only (never shipped).

TinyRefiner: identity plus a small MLP delta on each point, plus 0.01 x the sum of the valid history steps'
offsets from the present (zero for a present-only history, so history reaching the model is observable);
TinyBaseline: constant velocity from the last
two observed points with a lateral spread per mode. `nan_above` makes the refiner emit NaN for every
agent of a scene whose first agent has x > nan_above (to test INTERNAL on non-finite output).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from model import io_spec
from model.export import example_inputs, export_onnx

K, T = io_spec.NUM_MODES, io_spec.FUT_STEPS


class TinyRefiner(nn.Module):
    def __init__(self, nan_above: float | None = None) -> None:
        super().__init__()
        torch.manual_seed(0)
        self.mlp = nn.Sequential(nn.Linear(2 + 3, 16), nn.Tanh(), nn.Linear(16, 2))
        self.nan_above = nan_above

    def forward(self, modes, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask):  # noqa: ANN001
        hist = ((hist_xy - pose[:, :, None, :2]) * hist_mask[..., None].float()).sum(2)  # (B, A, 2)
        rel = modes - pose[:, :, None, None, :2]
        feat = torch.cat([rel * 0.01, pose[:, :, None, None, :].expand(*modes.shape[:-1], 3) * 0.01], -1)
        lane_term = (lanes.sum((1, 2, 3)) * 0.0 + lane_attr.sum((1, 2)) * 0.0 + lane_mask.float().sum(1) * 0.0)[
            :, None, None, None, None
        ]
        out = modes + 0.1 * self.mlp(feat) + lane_term + 0.01 * hist[:, :, None, None, :]
        out = out * agent_mask[:, :, None, None, None].float()
        if self.nan_above is not None:
            bad = (pose[:, :1, 0] > self.nan_above)[:, :, None, None, None]
            out = torch.where(bad, torch.full_like(out, float("nan")), out)
        return out


class TinyBaseline(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.spread = nn.Parameter(torch.linspace(-1.0, 1.0, K))
        self.logit = nn.Linear(2, K)

    def forward(self, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask):  # noqa: ANN001
        both = (hist_mask[:, :, -1] & hist_mask[:, :, -2]).float()[..., None]
        vel = (hist_xy[:, :, -1] - hist_xy[:, :, -2]) * both  # (B, A, 2) per step
        steps = torch.arange(1, T + 1, dtype=torch.float32)[:, None]  # (T, 1)
        normal = torch.stack([-vel[..., 1], vel[..., 0]], -1)
        fut = (
            pose[:, :, None, None, :2]
            + steps * vel[:, :, None, None, :]
            + self.spread[:, None, None] * steps * 0.05 * normal[:, :, None, None, :]
        )
        fut = fut * agent_mask[:, :, None, None, None].float()
        ctx = torch.stack(
            [
                (vel.norm(dim=-1) * agent_mask.float()).sum(1),
                lane_mask.float().sum(1) + lanes.sum((1, 2, 3)) * 0.0 + lane_attr.sum((1, 2)) * 0.0,
            ],
            -1,
        )
        return fut, self.logit(ctx * 0.01)


def export_fixtures(out: Path, nan_above: float | None = None) -> Path:
    """Export both fixture models with sidecars into `out`; returns `out`."""
    torch.set_num_threads(1)
    meta = {"version": "test-0", "training_data": "none (test fixture)"}
    ref = TinyRefiner(nan_above)
    export_onnx(ref, io_spec.REFINER_CONTRACT, example_inputs(io_spec.REFINER_CONTRACT), out / "refiner.onnx", meta)
    base = TinyBaseline()
    export_onnx(
        base,
        io_spec.BASELINE_CONTRACT,
        example_inputs(io_spec.BASELINE_CONTRACT),
        out / "baseline.onnx",
        meta,
    )
    return out
