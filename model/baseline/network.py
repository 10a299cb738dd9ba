"""Joint baseline forecaster (AutoBots / HiVT flavoured), dense and ONNX-exportable.

Glossary: `a` agents, `l` lanes, `m` modes; `x_a` agent features (B, A, D); `x_l` lane features (B, L, D);
`r_a2a` relative pose of agent j in agent i's frame (B, A, A, D); `r_l2a` relative pose of a gathered lane in
the agent's frame (B, A, k, D). Every input feature is expressed in a local frame (agent or lane), so the
network is invariant to translating and rotating the scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from model import io_spec
from model.baseline.layers import (
    MLP,
    RelativeAttention,
    lane_pair_keys,
    rel_pose_features,
    to_local,
    to_scene,
)
from model.nn.geometry import heading_of
from model.nn.history import HistoryEncoder


@dataclass(frozen=True)
class BaselineConfig:
    """Network hyper-parameters (horizons and K come from io_spec)."""

    width: int = 128
    heads: int = 8
    enc_layers: int = 2
    dec_layers: int = 1
    lane_topk: int = 16  # lanes gathered per agent by the encoder
    end_lane_topk: int = 8  # lanes the refinement stage gathers per proposed end point
    end_lane_radius: float = 30.0  # metres; the lanes it reads per end point
    agent_radius: float = io_spec.TT_RADIUS
    dropout: float = 0.0
    refine_stage: bool = False  # second pass that re-reads the lanes around each proposed end point


class LaneEncoder(nn.Module):
    """Lane piece -> feature, in the lane's own frame (centre, direction of first to last point)."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.mlp = MLP(io_spec.LANE_POINTS * 2 + io_spec.LANE_ATTR_DIM, width, width)

    def forward(self, lanes: Tensor, lane_attr: Tensor) -> tuple[Tensor, Tensor]:
        """lanes (B, L, P, 2), lane_attr (B, L, C) -> features (B, L, D), lane pose (B, L, 3)."""
        centre = lanes.mean(dim=2)
        d = lanes[:, :, -1] - lanes[:, :, 0]
        heading = heading_of(d)  # 0 for a zero-length or padded lane, also in onnxruntime
        pose = torch.cat([centre, heading.unsqueeze(-1)], dim=-1)
        local = to_local(lanes, pose.unsqueeze(2))
        return self.mlp(torch.cat([local.flatten(2), lane_attr], dim=-1)), pose


class Block(nn.Module):
    """Pre-norm relative attention + feed-forward over (B, W, A, D) world features."""

    def __init__(self, width: int, heads: int, dropout: float) -> None:
        super().__init__()
        self.norm_q = nn.LayerNorm(width)
        self.norm_kv = nn.LayerNorm(width)
        self.attn = RelativeAttention(width, heads)
        self.norm_ff = nn.LayerNorm(width)
        self.ff = MLP(width, 2 * width, width)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, pair: Tensor, mask: Tensor, self_attend: bool) -> Tensor:
        """self_attend: keys are the queries' own worlds (agent-agent); else only `pair` (lanes)."""
        h = self.norm_q(x)
        node = self.norm_kv(x) if self_attend else None
        pair = pair if self_attend else self.norm_kv(pair)
        x = x + self.drop(self.attn(h, pair, mask, node))
        return x + self.drop(self.ff(self.norm_ff(x)))


def end_pose(local: Tensor, min_move: float = 0.5) -> Tensor:
    """End point and heading of trajectories (..., T, 2) in the agent frame -> (..., 3).

    Heading = direction of the last second of motion; 0 (the agent's present heading) for paths that move
    less than `min_move` metres in it, whose direction is noise.
    """
    end = local[..., -1, :]
    d = end - local[..., -1 - int(round(1.0 / io_spec.DT)), :]
    heading = heading_of(d)
    moving = torch.linalg.vector_norm(d, dim=-1) > min_move
    return torch.cat([end, torch.where(moving, heading, torch.zeros_like(heading)).unsqueeze(-1)], dim=-1)


class EndpointStage(nn.Module):
    """Second pass (QCNet-style proposal -> refinement): each world's proposal is encoded, attends to the top-k
    lanes around its own end point and to the other agents of its world, and adds an offset to the proposal.

    The offset head starts at zero, so a first stage trained alone is the exact starting point.
    """

    def __init__(self, cfg: BaselineConfig) -> None:
        super().__init__()
        d = cfg.width
        self.topk, self.radius = cfg.end_lane_topk, cfg.end_lane_radius
        self.traj = MLP(io_spec.FUT_STEPS * 2, d, d)
        self.rel_l2e = MLP(5, d, d)
        self.null_lane = nn.Parameter(torch.zeros(d))
        self.lane_blk = Block(d, cfg.heads, cfg.dropout)
        self.agent_blk = Block(d, cfg.heads, cfg.dropout)
        self.head = MLP(d, 2 * d, io_spec.FUT_STEPS * 2)
        nn.init.zeros_(self.head[-1].weight)
        nn.init.zeros_(self.head[-1].bias)

    def forward(
        self,
        x: Tensor,
        local: Tensor,
        pose: Tensor,
        lane_feat: Tensor,
        lane_pose: Tensor,
        lanes: Tensor,
        lane_mask: Tensor,
        r_a2a: Tensor,
        a_mask: Tensor,
    ) -> Tensor:
        """x (B, K, A, D) world features; local (B, K, A, T, 2) proposals in the agent frame; pose (B, A, 3);
        lane_feat (B, L, D), lane_pose (B, L, 3), lanes (B, L, P, 2), lane_mask (B, L) scene frame;
        r_a2a (B, A, A, D), a_mask (B, A, A). Returns refined proposals (B, K, A, T, 2), agent frame."""
        B, K, A, T, _ = local.shape
        x = x + self.traj(local.flatten(-2))
        e_local = end_pose(local)  # (B, K, A, 3) agent frame
        e_xy = to_scene(e_local[..., :2], pose.unsqueeze(1))
        e = torch.cat([e_xy, (e_local[..., 2] + pose[..., 2].unsqueeze(1)).unsqueeze(-1)], dim=-1).view(B, K * A, 3)
        pair, valid = lane_pair_keys(
            e, lane_feat, lane_pose, lanes, lane_mask, self.topk, self.radius, self.rel_l2e, self.null_lane
        )
        h = self.lane_blk(x.reshape(B, 1, K * A, -1), pair, valid, self_attend=False).view(B, K, A, -1)
        h = self.agent_blk(h, r_a2a, a_mask, self_attend=True)
        return local + self.head(h).view(B, K, A, T, 2)


class BaselineForecaster(nn.Module):
    """forward(hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask) -> (modes, mode_logits).

    Inputs follow `io_spec.BASELINE_CONTRACT` (scene frame, metres).
    Returns:
        modes: (B, A, K, T, 2) scene frame, metres; mode k of every agent forms joint world k.
        mode_logits: (B, K) unnormalised world scores.
    """

    def __init__(self, cfg: BaselineConfig = BaselineConfig()) -> None:
        super().__init__()
        d = cfg.width
        self.cfg = cfg
        self.hist = HistoryEncoder(d)
        self.lane = LaneEncoder(d)
        self.rel_a2a = MLP(5, d, d)
        self.rel_l2a = MLP(5, d, d)
        self.null_lane = nn.Parameter(torch.zeros(d))
        self.enc_lane = nn.ModuleList(Block(d, cfg.heads, cfg.dropout) for _ in range(cfg.enc_layers))
        self.enc_agent = nn.ModuleList(Block(d, cfg.heads, cfg.dropout) for _ in range(cfg.enc_layers))
        self.mode_emb = nn.Parameter(torch.randn(io_spec.NUM_MODES, d) * 0.5)
        self.mode_in = MLP(d, d, d)
        self.dec_lane = nn.ModuleList(Block(d, cfg.heads, cfg.dropout) for _ in range(cfg.dec_layers))
        self.dec_agent = nn.ModuleList(Block(d, cfg.heads, cfg.dropout) for _ in range(cfg.dec_layers))
        self.head = MLP(d, 2 * d, io_spec.FUT_STEPS * 2)
        self.score = MLP(d, d, 1)
        self.refine = EndpointStage(cfg) if cfg.refine_stage else None  # "refine" = its state-dict prefix

    def _lane_context(self, pose: Tensor, lanes: Tensor, lane_attr: Tensor, lane_mask: Tensor):
        """Top-k nearest lanes per agent plus a learned null lane: keys (B, A, k+1, D), mask (B, A, k+1);
        also every lane's feature (B, L, D) and pose (B, L, 3) for the refinement stage."""
        lane_feat, lane_pose = self.lane(lanes, lane_attr)
        pair, valid = lane_pair_keys(
            pose,
            lane_feat,
            lane_pose,
            lanes,
            lane_mask,
            self.cfg.lane_topk,
            io_spec.SCENE_LANE_RADIUS,
            self.rel_l2a,
            self.null_lane,
        )
        return pair, valid, lane_feat, lane_pose

    def forward(self, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask):
        modes, logits, _ = self.forward_with_embeddings(
            hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask
        )
        return modes, logits

    def forward_with_embeddings(self, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask):
        """`forward` plus each (agent, mode)'s decoder feature, (B, A, K, D): the per-mode embedding that the
        embedding-aware refiner of `Predict` reads (as the official SRefiner reads its forecaster's)."""
        B, A = agent_mask.shape
        K = io_spec.NUM_MODES
        x = self.hist(hist_xy, hist_mask, pose).unsqueeze(1)  # (B, 1, A, D)
        l_pair, l_mask, lane_feat, lane_pose = self._lane_context(pose, lanes, lane_attr, lane_mask)
        rel_in = rel_pose_features(pose.unsqueeze(2), pose.unsqueeze(1))  # (B, A, A, 5): j seen from i
        r_a2a = self.rel_a2a(rel_in)
        order = torch.cumsum(torch.ones_like(agent_mask, dtype=torch.int64), dim=1)  # (B, A): 1..A
        eye = order.unsqueeze(2) == order.unsqueeze(1)
        a_mask = (agent_mask.unsqueeze(1) & (rel_in[..., 4] < self.cfg.agent_radius)) | eye
        for lane_blk, agent_blk in zip(self.enc_lane, self.enc_agent, strict=True):
            x = lane_blk(x, l_pair, l_mask, self_attend=False)
            x = agent_blk(x, r_a2a, a_mask, self_attend=True)
        x = self.mode_in(x + self.mode_emb.view(1, K, 1, -1))  # (B, K, A, D): one world per mode
        for lane_blk, agent_blk in zip(self.dec_lane, self.dec_agent, strict=True):
            x = lane_blk(x, l_pair, l_mask, self_attend=False)
            x = agent_blk(x, r_a2a, a_mask, self_attend=True)
        local = self.head(x).view(B, K, A, io_spec.FUT_STEPS, 2)
        if self.refine is not None:
            local = self.refine(x, local, pose, lane_feat, lane_pose, lanes, lane_mask, r_a2a, a_mask)
        modes = to_scene(local.permute(0, 2, 1, 3, 4), pose.view(B, A, 1, 1, 3))
        m = agent_mask.to(x.dtype).view(B, 1, A, 1)
        pooled = (x * m).sum(2) / m.sum(2).clamp(min=1.0)
        return modes, self.score(pooled).squeeze(-1), x.transpose(1, 2)


def model_from_checkpoint(ckpt: dict[str, Any]) -> BaselineForecaster:
    """The forecaster (eval mode) that a loaded checkpoint ({config, state_dict, meta}) describes."""
    model = BaselineForecaster(BaselineConfig(**ckpt["config"]))
    model.load_state_dict(ckpt["state_dict"])
    return model.eval()


def build_from_checkpoint(path: str | Path) -> tuple[BaselineForecaster, dict[str, Any]]:
    """Load a trained forecaster (eval mode) and its metadata (network config + the checkpoint's meta without
    the training state): what the ONNX sidecar records."""
    from model.harness import load_checkpoint, shippable

    ckpt = load_checkpoint(path)
    return model_from_checkpoint(ckpt), {"config": ckpt["config"], **shippable(ckpt)["meta"]}
