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

from dataclasses import asdict
from pathlib import Path
from typing import Any, NamedTuple

import torch
from torch import Tensor, nn

from model.nn.attention import EdgeBiasSelfAttention, NeighbourAttention
from model.nn.embedding import MLP, FourierEmbedding
from model.nn.geometry import from_frame, rotate, rotation, rotation_of, safe_norm, to_frame
from model.nn.rows import leading_sizes, on_rows
from model.refiner import topology as topo
from model.refiner.config import RefinerConfig, refiner_config_from_dict
from model.refiner.context import SceneContext


class Keys(NamedTuple):
    """What one segment's topology gives the attention (`SRefiner._topology`): tt_edge (B, K, A, A, D) or
    (B, 1, A, A, D), tt_mask (B, K, A, A), tl_kv (B, A, K', M, D), tl_mask (B, A, K, M), and pairs: tt_edge's
    leading sizes (`model.nn.rows.leading_sizes`), None when tt_edge is broadcast over the modes."""

    tt_edge: Tensor
    tt_mask: Tensor
    tl_kv: Tensor
    tl_mask: Tensor
    pairs: Tensor | None


class _Stage(nn.Module):
    """One SoftBraidAttn step: `layers_per_iter` x (trajectory-trajectory then trajectory-lane attention)."""

    def __init__(self, cfg: RefinerConfig) -> None:
        super().__init__()
        n = cfg.layers_per_iter
        tt = EdgeBiasSelfAttention if cfg.tt_attention == "edge_bias" else NeighbourAttention
        self.tt = nn.ModuleList(tt(cfg.dim, cfg.heads, cfg.dropout) for _ in range(n))
        self.tl = nn.ModuleList(NeighbourAttention(cfg.dim, cfg.heads, cfg.dropout) for _ in range(n))
        m = n if cfg.mode_attention else 0
        self.tm = nn.ModuleList(NeighbourAttention(cfg.dim, cfg.heads, cfg.dropout) for _ in range(m))


class SRefiner(nn.Module):
    """Refines K joint modes of A agents; `forward` returns every iteration's output."""

    def __init__(self, cfg: RefinerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, t = cfg.dim, cfg.fut_steps
        self.pe = FourierEmbedding(cfg.num_freqs, in_features=t * 2)
        self.traj_enc = MLP((t * 2 * self.pe.expansion, 2 * d, d))
        self.context = (
            SceneContext(
                d,
                cfg.heads,
                cfg.dropout,
                cfg.tt_radius,
                cfg.context_lanes,
                cfg.context_lane_radius,
                cfg.lane_points,
                cfg.lane_attr_dim,
            )
            if cfg.context
            else None
        )
        self.fuse = MLP((2 * d, 2 * d, d)) if cfg.context else None
        self.embed_in = MLP((cfg.mode_embed_dim, 2 * d, d)) if cfg.mode_embed_dim > 0 else None
        tt_in = topo.TT_FEATURES if cfg.topology in ("softbraid_tt", "full_static", "full") else topo.POSE_FEATURES
        self.tt_phi = MLP((tt_in, d, d, d))
        self.lane_enc = MLP((cfg.lane_points * 2 + cfg.lane_attr_dim, d, d))
        self.tl_lambda = MLP((topo.TL_FEATURES, d, d)) if self._tl_soft else None
        self.tl_phi = MLP((d, d, d, d))
        self.mode_edge = MLP((3, d, d)) if cfg.mode_attention else None
        n_stages = (1 if cfg.shared_iterations else cfg.iters) * cfg.segments  # [iteration][segment]
        self.stages = nn.ModuleList(_Stage(cfg) for _ in range(n_stages))
        self.iter_embed = nn.Parameter(torch.zeros(cfg.iters, d))
        self.segment_embed = nn.Parameter(torch.zeros(cfg.segments, d)) if cfg.segments > 1 else None
        # log b of the Laplace training loss per future step and coordinate (cfg.loss_scale); unused by forward
        self.log_scale = nn.Parameter(torch.zeros(t, 2)) if cfg.loss_scale else None
        piece = t // cfg.segments  # steps per segment
        self.scale_head = MLP((d, d, piece)) if cfg.scale_head else None  # per-sample log b offset, training only
        self.head = MLP((d, 2 * d, piece * 2))  # one segment's local-frame deltas
        with torch.no_grad():  # start close to the identity refinement: small, smooth first deltas
            self.head[-1].weight.mul_(0.1)
            self.head[-1].bias.zero_()
            if self.scale_head is not None:  # starts at the per-step scale log_scale
                self.scale_head[-1].weight.zero_()
                self.scale_head[-1].bias.zero_()

    @property
    def _tt_soft(self) -> bool:
        return self.cfg.topology in ("softbraid_tt", "full_static", "full")

    @property
    def _edge_bias(self) -> bool:
        return self.cfg.tt_attention == "edge_bias"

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
        mode_embed: Tensor | None = None,
        final_only: bool = False,
        with_scale: bool = False,
    ) -> Tensor | tuple[Tensor, Tensor]:
        """Refine; returns (I, B, A, K, T, 2) scene-frame trajectories Y_1..Y_I ((1, ...) Y_I with `final_only`,
        which skips the earlier iterations' scene-frame outputs: nothing in an exported graph reads them).

        mode_embed: (B, A, K, E) the forecaster's per-mode embeddings, required iff `cfg.mode_embed_dim` > 0.
        with_scale: also return (I, B, A, K, T) per-sample log Laplace scale offsets (`cfg.scale_head`, training).
        """
        cfg = self.cfg
        origin, rot = pose[..., :2], rotation(pose[..., 2])
        pad = max(cfg.lane_topk, cfg.context_lanes if cfg.context else 0)
        table = topo.lane_table(lanes, lane_attr, lane_mask, pad)
        frame = origin[:, :, None], rot[:, :, None]  # (B, A, 1, 2), (B, A, 1, ROTATION_DIM): one per agent, all modes
        y = to_frame(modes[..., 0], modes[..., 1], *frame).flatten(-2)  # local frame, (B, A, K, T * 2)
        enc, tokens = self.traj_enc, leading_sizes(y)  # (B, A, K): shared by traj_enc, fuse and head
        feat = on_rows(lambda r: enc.after_first(self.pe.linear(r, enc[0])), y, tokens)  # traj_enc(pe(y)), (B, A, K, D)
        if self.context is not None and self.fuse is not None:
            ctx = self.context(hist_xy, hist_mask, pose, agent_mask, table)
            feat = self.fuse(torch.cat([feat, ctx.unsqueeze(2).expand_as(feat)], -1), tokens)
        if self.embed_in is not None:
            if mode_embed is None:
                raise ValueError("this refiner reads the forecaster's mode embeddings: pass mode_embed")
            feat = feat + self.embed_in(mode_embed)
        pose_edge = topo.relative_pose(origin, rot) if not self._tt_soft else None
        keys: list[Keys] | None = None  # per segment
        outs, scales = [], []
        if with_scale and self.scale_head is None:
            raise ValueError("with_scale needs a network built with scale_head=true")

        def scene_frame(y_local: Tensor) -> Tensor:
            return from_frame(y_local[..., 0::2], y_local[..., 1::2], *frame)  # (x, y) pairs -> (B, A, K, T, 2)

        segs = cfg.segments
        path = path_frame(y) if cfg.delta_frame == "path" else None  # (B, A, K, T, 2), from Y0, fixed
        for it in range(cfg.iters):
            if keys is None or cfg.topology != "full_static":
                y_scene = modes if it == 0 else scene_frame(y)
                src = y_scene.detach() if cfg.detach_topology else y_scene
                keys = [
                    self._topology(kin, origin, rot, table, agent_mask, pose_edge) for kin in self._pieces(src, origin)
                ]
            deltas, seg_scales = [], []
            for s in range(segs):  # the tokens carry over; a segment does not see the deltas of the ones before it
                stage = self.stages[(0 if cfg.shared_iterations else it) * segs + s]
                feat = self._attend(stage, feat, keys[s], self._mode_keys(y))
                token = feat + self.iter_embed[it]
                if self.segment_embed is not None:
                    token = token + self.segment_embed[s]
                deltas.append(self.head(token, tokens))  # local-frame deltas of segment s, (B, A, K, T / S * 2)
                if with_scale and self.scale_head is not None:
                    seg_scales.append(self.scale_head(token))
            step = _joined(deltas)  # (B, A, K, T * 2)
            if path is not None:  # (along, across) of each step's direction -> agent frame
                step = rotate(step.unflatten(-1, (cfg.fut_steps, 2)), rotation_of(path)).flatten(-2)
            y = y + step
            if not final_only or it == cfg.iters - 1:
                outs.append(scene_frame(y))
            if seg_scales:
                scales.append(_joined(seg_scales))
        return (torch.stack(outs), torch.stack(scales)) if with_scale else torch.stack(outs)

    def _pieces(self, y_scene: Tensor, origin: Tensor) -> list[Tensor]:
        """Kinematics (`topology.kinematics`, (B, A, K, T, 6)) of the whole horizon, cut into the segments' steps."""
        cfg = self.cfg
        kin = topo.kinematics(y_scene, origin, cfg.dt)  # shared by T-T and T-L
        if cfg.segments == 1:
            return [kin]
        n = cfg.fut_steps // cfg.segments
        return [kin[..., s * n : (s + 1) * n, :] for s in range(cfg.segments)]

    def _topology(
        self,
        kin: Tensor,
        origin: Tensor,
        rot: Tensor,
        lanes: topo.Lanes,
        agent_mask: Tensor,
        pose_edge: Tensor | None,
    ) -> Keys:
        """Keys and masks of one segment (kin: its (B, A, K, T', 6) kinematics, `_pieces`): tt_edge (B, K, A, A, D),
        tt_mask (B, K, A, A), tl_kv (B, A, K', M, D) (K' = 1 when the lanes are chosen once per agent and the
        topology has no lambda term, else K), tl_mask (B, A, K, M), and tt_edge's leading sizes (None when it is
        broadcast over the modes). With edge-bias attention tt_edge is tt_phi without its last Linear
        (`MLP.hidden`), which the attention folds into its own pair projection."""
        cfg = self.cfg
        with torch.set_grad_enabled(torch.is_grad_enabled() and not cfg.detach_topology):
            tt, tt_mask, tl = self._geometry(kin, origin, rot, lanes, agent_mask)
        pair = tt.feat if pose_edge is None else pose_edge
        pairs: Tensor | None = leading_sizes(pair)  # tt_phi's, and with soft topologies the pair projections
        # edge-bias attention folds tt_phi's last Linear into its pair projection (`_attend`)
        tt_edge = self.tt_phi.hidden(pair, pairs) if self._edge_bias else self.tt_phi(pair, pairs)
        if pose_edge is not None:
            tt_edge, pairs = tt_edge.unsqueeze(1), None  # (B, 1, A, A, D), same for every mode
        per_traj = leading_sizes(tl.feat)  # (B, A, K, M)
        lane_in = torch.cat([tl.lanes_local.flatten(-2), tl.attr], -1)  # (B, A, K', M, C)
        per_lane = per_traj if cfg.preselect_stride > 0 else leading_sizes(lane_in)  # K' = K, or 1 (`traj_lane`)
        lane = self.lane_enc(lane_in, per_lane)  # L_k^(i), (B, A, K', M, D)
        if self.tl_lambda is not None:  # broadcast to every trajectory: (B, A, K, M, D)
            lane, per_lane = lane + self.tl_lambda(tl.feat, per_traj), per_traj
        tl_kv = self.tl_phi(lane, per_lane)
        tl_mask = tl.valid & (tl.dist <= cfg.tl_radius) & agent_mask[:, :, None, None]
        return Keys(tt_edge, tt_mask, tl_kv, tl_mask, pairs)

    def _geometry(
        self,
        kin: Tensor,
        origin: Tensor,
        rot: Tensor,
        lanes: topo.Lanes,
        agent_mask: Tensor,
    ) -> tuple[topo.TrajTrajTopology, Tensor, topo.TrajLaneTopology]:
        """Parameter-free topology of kin (B, A, K, T', 6): T-T features and mask, T-L features of the gathered
        lanes."""
        cfg = self.cfg
        tt = topo.traj_traj(kin, rot)
        valid = agent_mask[:, None, :, None] & agent_mask[:, None, None, :]  # (B, 1, A, A)
        if cfg.topology == "braid":
            tt_mask = valid & topo.braid_mask(kin[..., :2], cfg.braid_eps)
        else:
            tt_mask = valid & (tt.dist <= cfg.tt_radius)
        tl = topo.traj_lane(kin, origin, rot, lanes, cfg.lane_topk, cfg.preselect_stride, cfg.tl_search_stride)
        return tt, tt_mask, tl

    def _mode_keys(self, y: Tensor) -> Tensor | None:
        """(B, A, K, K, D) edge of mode k' seen from mode k of the same agent (end-point offset, agent frame)."""
        if self.mode_edge is None:
            return None
        end = y[..., -2:]  # (B, A, K, 2) local frame
        diff = end.unsqueeze(2) - end.unsqueeze(3)  # (B, A, k, k', 2)
        return self.mode_edge(torch.cat([diff, safe_norm(diff).unsqueeze(-1)], -1))

    def _attend(self, stage: _Stage, feat: Tensor, keys: Keys, mode_edge: Tensor | None = None) -> Tensor:
        """feat (B, A, K, D) -> (B, A, K, D): per layer, T-T attention within each mode, [attention over the
        agent's own modes,] then T-L attention, with one segment's `Keys` (`_topology`)."""
        for i, (tt, tl) in enumerate(zip(stage.tt, stage.tl, strict=True)):
            f = feat.transpose(1, 2)  # (B, K, A, D)
            if isinstance(tt, EdgeBiasSelfAttention):  # phi(sigma(i <- j)) as a logit bias and a value offset
                terms = tt.pair_terms(keys.tt_edge, after=self.tt_phi.last, lead=keys.pairs)
                f = tt(f, *terms, keys.tt_mask).transpose(1, 2)
            else:  # keys F_j + phi(sigma(i <- j))
                f = tt(f, f.unsqueeze(2) + keys.tt_edge, keys.tt_mask).transpose(1, 2)
            if mode_edge is not None:
                every = torch.ones_like(mode_edge[..., 0], dtype=torch.bool)
                f = stage.tm[i](f, f.unsqueeze(2) + mode_edge, every)  # keys F_k' + phi(Y_k' - Y_k)
            feat = tl(f, keys.tl_kv, keys.tl_mask)
        return feat


PATH_FRAME_BIAS_M = 0.05  # metres of the agent's heading added to each step's displacement before normalising


def path_frame(y: Tensor) -> Tensor:
    """Unit direction of travel of every step: y (..., T * 2) local-frame positions (present position = origin,
    heading = +x) -> (..., T, 2) (cos, sin) of the direction of y_t - y_{t-1} (y_{-1} = 0), turned towards +x for
    steps much shorter than PATH_FRAME_BIAS_M. Detached: a fixed basis, not something to learn through."""
    pts = y.detach().unflatten(-1, (-1, 2))
    prev = torch.cat([torch.zeros_like(pts[..., :1, :]), pts[..., :-1, :]], -2)
    d = pts - prev + torch.tensor([PATH_FRAME_BIAS_M, 0.0], dtype=y.dtype, device=y.device)
    return d / safe_norm(d).unsqueeze(-1)


def _joined(parts: list[Tensor]) -> Tensor:
    """The segments' per-step outputs side by side on the last axis (one segment: itself, no Concat node)."""
    return parts[0] if len(parts) == 1 else torch.cat(parts, -1)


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
        mode_embed: Tensor | None = None,
    ) -> Tensor:
        args = (modes, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask, mode_embed)
        out = self.model(*args, final_only=True)
        assert isinstance(out, Tensor)
        return out[0]


# keys that leave the weights' shapes as they are
INFERENCE_OVERRIDES = ("topology", "preselect_stride", "lane_topk", "tl_search_stride")


def build_from_checkpoint(
    path: str | Path, overrides: dict[str, Any] | None = None
) -> tuple[ExportWrapper, dict[str, Any]]:
    """A refiner checkpoint (`model.harness` schema: best.pt / last.pt of a run, artifacts/refiner.pt) ->
    (eval-mode ExportWrapper, sidecar metadata).

    overrides: inference-time changes of the trained configuration (`INFERENCE_OVERRIDES`, e.g. the topology
    computed once instead of per iteration), to measure what a cheaper algorithm costs in accuracy.
    """
    from model.harness import load_checkpoint

    state = load_checkpoint(path)
    bad = set(overrides or {}) - set(INFERENCE_OVERRIDES)
    if bad:
        raise ValueError(f"only {INFERENCE_OVERRIDES} can be overridden at inference, not {sorted(bad)}")
    cfg = refiner_config_from_dict({**state["config"], **(overrides or {})})
    model = SRefiner(cfg)
    model.load_state_dict(state["state_dict"])
    meta = {
        "topology": cfg.topology,
        "reads_history": cfg.context,
        "refiner_config": asdict(cfg),
        "training_run": _training_run(state["meta"].get("train_config") or {}),
    }
    if "truncated" in state["meta"]:  # `srefiner truncate-refiner`: the first iterations of a trained refiner
        meta["truncated"] = state["meta"]["truncated"]
    earlier = [_lineage_entry(e) for e in state["meta"].get("lineage") or []]
    if earlier:  # the runs whose weights this one started from, oldest first (`model.harness.lineage_of`)
        meta["lineage"] = earlier
    return ExportWrapper(model).eval(), meta


TRAINING_RUN_KEYS = (
    "pred_dir",
    "mix_pred_dir",
    "mix_prob",
    "max_train_scenes",
    "epochs",
    "lr",
    "loss",
    "huber_beta",
    "final_weight",
    "history_dropout",
    "physics_prob",
    "degraded_pred_dir",
    "degraded_prob",
    "teacher_checkpoint",
    "distill_weight",
    "init_checkpoint",
)


def _training_run(train_config: dict[str, Any]) -> dict[str, Any]:
    """The training inputs and schedule of the run a checkpoint came from (its meta.train_config)."""
    return {k: train_config[k] for k in TRAINING_RUN_KEYS if k in train_config}


def _lineage_entry(entry: dict[str, Any]) -> dict[str, Any]:
    """One earlier run of a checkpoint's lineage: its output directory (`run`, the name that tells runs apart:
    `init_checkpoint` paths such as artifacts/refiner.pt are reused), its training inputs, the epoch its weights were
    taken at, and the cut (`truncated`) if that run's output was truncated before the next run started from it."""
    config = entry.get("train_config") or {}
    out = {"run": config.get("out_dir"), **_training_run(config), "epoch": entry.get("epoch")}
    if entry.get("truncated"):
        out["truncated"] = entry["truncated"]
    return out
