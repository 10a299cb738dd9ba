"""Present scene context of every agent for the refiner's initial trajectory tokens F0.

Each agent's observed history (its own frame), then one attention over its neighbours (their history features
plus their present pose in its frame) and one over the lanes nearest its present position (points in its
frame). Only the scene is read, never a forecaster's internals, so any forecaster's modes can be refined.
Agents whose history is unknown (only the present step valid) still get their neighbours and lanes.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from model.nn.attention import NeighbourAttention
from model.nn.embedding import MLP
from model.nn.geometry import rotation, safe_norm, to_frame
from model.nn.history import HistoryEncoder
from model.refiner import topology as topo


class SceneContext(nn.Module):
    """(history, present poses, lanes) -> (B, A, D) context feature per agent."""

    def __init__(
        self,
        dim: int,
        heads: int,
        dropout: float,
        agent_radius: float,
        lane_topk: int,
        lane_radius: float,
        lane_points: int,
        lane_attr_dim: int,
    ) -> None:
        super().__init__()
        self.agent_radius, self.lane_topk, self.lane_radius = agent_radius, lane_topk, lane_radius
        self.hist = HistoryEncoder(dim)
        self.pose_edge = MLP((topo.POSE_FEATURES + 1, dim, dim))
        self.agents = NeighbourAttention(dim, heads, dropout)
        self.lane_enc = MLP((lane_points * 2 + lane_attr_dim, dim, dim))
        self.lanes = NeighbourAttention(dim, heads, dropout)

    def forward(
        self,
        hist_xy: Tensor,
        hist_mask: Tensor,
        pose: Tensor,
        agent_mask: Tensor,
        lanes: topo.Lanes,
    ) -> Tensor:
        """Context features.

        Args:
            hist_xy (B, A, H, 2), hist_mask (B, A, H), pose (B, A, 3), agent_mask (B, A): scene frame.
            lanes: `topology.lane_table` with at least lane_topk lanes (the caller pads with masked lanes).

        Returns:
            (B, A, D); padded agents get finite values that nothing reads.
        """
        origin, rot = pose[..., :2], rotation(pose[..., 2])
        x = self.hist(hist_xy, hist_mask, pose)
        rel = topo.relative_pose(origin, rot)  # (B, i, j, 4): j in frame i
        dist = safe_norm(rel[..., :2])
        edge = self.pose_edge(torch.cat([rel, dist.unsqueeze(-1)], -1))
        near = agent_mask[:, :, None] & agent_mask[:, None, :] & (dist <= self.agent_radius)
        x = self.agents(x, x.unsqueeze(1) + edge, near)  # keys: h_j + phi(pose of j in frame i)
        idx = topo.preselect_lanes(origin[:, :, None, None], lanes.points, lanes.mask, self.lane_topk, 1)
        sel = topo.select_lanes(lanes, idx)  # (B, A, 1, M, ...)
        local = to_frame(sel.x[:, :, 0], sel.y[:, :, 0], origin[:, :, None], rot[:, :, None])  # (B, A, M, P, 2)
        lane_dist = safe_norm(local).amin(-1)  # (B, A, M) nearest lane point, metres
        valid = sel.valid[:, :, 0] & (lane_dist <= self.lane_radius)
        kv = self.lane_enc(torch.cat([local.flatten(-2), sel.attr[:, :, 0]], -1))
        return self.lanes(x, kv, valid & agent_mask[..., None])
