"""SRefiner: iterative soft-braid refinement of multi-agent joint modes (paper Sec. 3.4).

Glossary: Y (trajectories), F (trajectory tokens, one per agent and mode), sigma / tt (trajectory-trajectory
topology), lambda / tl (trajectory-lane topology), "local" = frame of the trajectory's own agent (origin =
present position, x-axis = present heading). Only local-frame quantities enter the network; outputs are
local-frame deltas rotated back, so the refiner is equivariant to rotations and translations of the scene.

Tensor contract (`model.io_spec.REFINER_CONTRACT`): modes (B, A, K, T, 2) scene frame, hist_xy (B, A, H, 2)
scene frame, hist_mask (B, A, H) (only the present valid = history unknown), pose (B, A, 3), agent_mask (B, A),
lanes (B, L, P, 2) scene frame, lane_attr (B, L, C), lane_mask (B, L).

F0 = fuse(MLP(PE(Y0)), context) with `cfg.context` (`model.refiner.context.SceneContext`: observed history,
neighbours and nearby lanes at the present), else MLP(PE(Y0)) alone (the "no context" ablation, which ignores
the history inputs and therefore cannot be exported under the contract).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from model.nn.attention import NeighbourAttention
from model.nn.embedding import MLP, FourierEmbedding
from model.nn.geometry import rotate, rotate_inv, rotation
from model.refiner import topology as topo
from model.refiner.config import RefinerConfig, refiner_config_from_dict
from model.refiner.context import SceneContext


class _Stage(nn.Module):
    """One SoftBraidAttn step: `layers_per_iter` x (trajectory-trajectory then trajectory-lane attention)."""

    def __init__(self, cfg: RefinerConfig) -> None:
        super().__init__()
        n = cfg.layers_per_iter
        self.tt = nn.ModuleList(NeighbourAttention(cfg.dim, cfg.heads, cfg.dropout) for _ in range(n))
        self.tl = nn.ModuleList(NeighbourAttention(cfg.dim, cfg.heads, cfg.dropout) for _ in range(n))


class SRefiner(nn.Module):
    """Refines K joint modes of A agents; `forward` returns every iteration's output."""

    def __init__(self, cfg: RefinerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, t = cfg.dim, cfg.fut_steps
        self.pe = FourierEmbedding(cfg.num_freqs)
        self.traj_enc = MLP((t * 2 * self.pe.expansion, 2 * d, d))
        self.context = (
            SceneContext(
                d, cfg.heads, cfg.dropout, cfg.tt_radius, cfg.context_lanes, cfg.context_lane_radius,
                cfg.lane_points, cfg.lane_attr_dim,
            )
            if cfg.context
            else None
        )
        self.fuse = MLP((2 * d, 2 * d, d)) if cfg.context else None
        tt_in = (
            topo.TT_FEATURES
            if cfg.topology in ("softbraid_tt", "full_static", "full")
            else topo.POSE_FEATURES
        )
        self.tt_phi = MLP((tt_in, d, d, d))
        self.lane_enc = MLP((cfg.lane_points * 2 + cfg.lane_attr_dim, d, d))
        self.tl_lambda = MLP((topo.TL_FEATURES, d, d)) if self._tl_soft else None
        self.tl_phi = MLP((d, d, d, d))
        n_stages = 1 if cfg.shared_iterations else cfg.iters
        self.stages = nn.ModuleList(_Stage(cfg) for _ in range(n_stages))
        self.iter_embed = nn.Parameter(torch.zeros(cfg.iters, d))
        self.head = MLP((d, 2 * d, t * 2))
        with torch.no_grad():  # start close to the identity refinement: small, smooth first deltas
            self.head[-1].weight.mul_(0.1)
            self.head[-1].bias.zero_()

    @property
    def _tt_soft(self) -> bool:
        return self.cfg.topology in ("softbraid_tt", "full_static", "full")

    @property
    def _tl_soft(self) -> bool:
        return self.cfg.topology in ("full_static", "full")

    def forward(
        self,
        modes: Tensor,
        hist_xy: Tensor,
        hist_mask: Tensor,
        pose: Tensor,
        agent_mask: Tensor,
        lanes: Tensor,
        lane_attr: Tensor,
        lane_mask: Tensor,
    ) -> Tensor:
        """Refine; returns (I, B, A, K, T, 2) scene-frame trajectories Y_1..Y_I."""
        cfg = self.cfg
        origin, rot = pose[..., :2], rotation(pose[..., 2])
        lanes, lane_attr, lane_mask = self._pad_lanes(lanes, lane_attr, lane_mask)
        rot_y = rot[:, :, None, None]  # (B, A, 1, 1, 2, 2)
        y = rotate_inv(modes - origin[:, :, None, None], rot_y)  # local frame
        feat = self.traj_enc(self.pe(y.flatten(-2)))  # (B, A, K, D)
        if self.context is not None and self.fuse is not None:
            ctx = self.context(hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask)
            feat = self.fuse(torch.cat([feat, ctx.unsqueeze(2).expand_as(feat)], -1))
        pose_edge = topo.relative_pose(origin, rot) if not self._tt_soft else None
        keys: tuple[Tensor, Tensor, Tensor, Tensor] | None = None
        outs = []
        for it in range(cfg.iters):
            y_scene = rotate(y, rot_y) + origin[:, :, None, None]
            if keys is None or cfg.topology != "full_static":
                src = y_scene.detach() if cfg.detach_topology else y_scene
                keys = self._topology(src, origin, rot, lanes, lane_attr, lane_mask, agent_mask, pose_edge)
            stage = self.stages[0 if cfg.shared_iterations else it]
            feat = self._attend(stage, feat, *keys)
            y = y + self.head(feat + self.iter_embed[it]).unflatten(-1, (cfg.fut_steps, 2))
            outs.append(rotate(y, rot_y) + origin[:, :, None, None])
        return torch.stack(outs)

    def _pad_lanes(
        self, lanes: Tensor, lane_attr: Tensor, lane_mask: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Append max(top-k) masked dummy lanes so every top-k is defined for any L >= 0 (static k in ONNX)."""
        k = max(self.cfg.lane_topk, self.cfg.context_lanes if self.cfg.context else 0)
        pad = lambda x: torch.cat([x, torch.zeros_like(x[:, :1]).expand(-1, k, *x.shape[2:])], 1)  # noqa: E731
        return (
            pad(lanes),
            pad(lane_attr),
            torch.cat([lane_mask, torch.zeros_like(lane_mask[:, :1]).expand(-1, k)], 1),
        )

    def _topology(
        self,
        y_scene: Tensor,
        origin: Tensor,
        rot: Tensor,
        lanes: Tensor,
        lane_attr: Tensor,
        lane_mask: Tensor,
        agent_mask: Tensor,
        pose_edge: Tensor | None,
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Keys and masks: tt_edge (B, K, A, A, D), tt_mask (B, K, A, A), tl_kv (B, A, K, M, D), tl_mask."""
        cfg = self.cfg
        with torch.set_grad_enabled(torch.is_grad_enabled() and not cfg.detach_topology):
            tt, tt_mask, tl, attr = self._geometry(y_scene, origin, rot, lanes, lane_attr, lane_mask, agent_mask)
        if pose_edge is None:
            tt_edge = self.tt_phi(tt.feat)
        else:
            tt_edge = self.tt_phi(pose_edge).unsqueeze(1)  # (B, 1, A, A, D), same for every mode
        lane = self.lane_enc(torch.cat([tl.lanes_local.flatten(-2), attr], -1))  # L_k^(i), (B, A, K, M, D)
        if self.tl_lambda is not None:
            lane = lane + self.tl_lambda(tl.feat)
        tl_mask = (
            topo.gather_lanes(lane_mask, tl.idx) & (tl.dist <= cfg.tl_radius) & agent_mask[:, :, None, None]
        )
        return tt_edge, tt_mask, self.tl_phi(lane), tl_mask

    def _geometry(
        self,
        y_scene: Tensor,
        origin: Tensor,
        rot: Tensor,
        lanes: Tensor,
        lane_attr: Tensor,
        lane_mask: Tensor,
        agent_mask: Tensor,
    ) -> tuple[topo.TrajTrajTopology, Tensor, topo.TrajLaneTopology, Tensor]:
        """Parameter-free topology: T-T features and mask, T-L features of the gathered lanes, their attributes."""
        cfg = self.cfg
        tt = topo.traj_traj(y_scene, origin, rot, cfg.dt)
        valid = agent_mask[:, None, :, None] & agent_mask[:, None, None, :]  # (B, 1, A, A)
        if cfg.topology == "braid":
            tt_mask = valid & topo.braid_mask(y_scene, cfg.braid_eps)
        else:
            tt_mask = valid & (tt.dist <= cfg.tt_radius)
        tl = topo.traj_lane(
            y_scene, origin, rot, lanes, lane_mask, cfg.lane_topk, cfg.preselect_stride, cfg.dt
        )
        return tt, tt_mask, tl, topo.gather_lanes(lane_attr, tl.idx)

    @staticmethod
    def _attend(
        stage: _Stage, feat: Tensor, tt_edge: Tensor, tt_mask: Tensor, tl_kv: Tensor, tl_mask: Tensor
    ) -> Tensor:
        """feat (B, A, K, D) -> (B, A, K, D): per layer, T-T attention within each mode, then T-L attention."""
        for tt, tl in zip(stage.tt, stage.tl, strict=True):
            f = feat.transpose(1, 2)  # (B, K, A, D)
            f = tt(f, f.unsqueeze(2) + tt_edge, tt_mask)  # keys F_j + phi(sigma(i <- j))
            feat = tl(f.transpose(1, 2), tl_kv, tl_mask)
        return feat


class ExportWrapper(nn.Module):
    """ONNX entry point: same inputs as `SRefiner`, returns only the final refined (B, A, K, T, 2)."""

    def __init__(self, model: SRefiner) -> None:
        super().__init__()
        self.model = model

    def forward(
        self,
        modes: Tensor,
        hist_xy: Tensor,
        hist_mask: Tensor,
        pose: Tensor,
        agent_mask: Tensor,
        lanes: Tensor,
        lane_attr: Tensor,
        lane_mask: Tensor,
    ) -> Tensor:
        return self.model(modes, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask)[-1]


def build_from_checkpoint(path: str | Path) -> tuple[ExportWrapper, dict[str, Any]]:
    """best.pt / last.pt of `model.refiner.train` -> (eval-mode ExportWrapper, sidecar metadata)."""
    state = torch.load(path, map_location="cpu", weights_only=False)
    values = state["config"].get("model", state["config"])  # best.pt: RefinerConfig; last.pt: TrainConfig
    cfg = refiner_config_from_dict(values)
    model = SRefiner(cfg)
    model.load_state_dict(state["model"])
    meta = {
        "topology": cfg.topology,
        "reads_history": cfg.context,
        "refiner_config": asdict(cfg),
        "training_run": _training_run(Path(path).parent / "config.json"),
    }
    return ExportWrapper(model).eval(), meta


TRAINING_RUN_KEYS = (
    "pred_dir", "mix_pred_dir", "mix_prob", "max_train_scenes", "epochs", "lr", "huber_beta", "final_weight",
    "history_dropout", "physics_prob", "init_checkpoint",
)


def _training_run(config_json: Path) -> dict[str, Any]:
    """The training inputs and schedule of the run a checkpoint came from (its run folder's config.json)."""
    if not config_json.is_file():
        return {}
    cfg = json.loads(config_json.read_text())
    return {k: cfg[k] for k in TRAINING_RUN_KEYS if k in cfg}
