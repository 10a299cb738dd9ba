"""Soft-braid topology (paper Sec. 3.2-3.3) and the BeTop braid mask, dense and batched.

Frames: `traj` arguments are scene-frame positions (metres); every feature returned is expressed in the
frame of the *query* agent i (origin O_i, heading theta_i), so the features are rotation/translation
invariant. Velocities (m/s) and accelerations (m/s^2) come from finite differences with the present
position prepended (`model.nn.geometry.velocity_acceleration`).

Axis names: B scenes, A agents (query i / key j), K modes, T future steps, L lanes, P lane points,
M gathered lanes per trajectory (top-k).
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from model.nn.geometry import rotate_inv, safe_norm, soft_direction, velocity_acceleration

TT_FEATURES: int = 11  # v_i, v_j, a_i, a_j (2 each), d_ij, (cos, sin) theta_ij
TL_FEATURES: int = 7  # v_i, a_i (2 each), d_ik, (cos, sin) theta_ik
DIRECTION_SCALE: float = 0.1  # metres; offsets much shorter than this have no meaningful direction
POSE_FEATURES: int = 4  # present position of j in frame i, (cos, sin) of the relative heading


class TrajTrajTopology(NamedTuple):
    """feat (B, K, A, A, TT_FEATURES) sigma(i <- j) in frame i; dist (B, K, A, A) d_ij, metres."""

    feat: Tensor
    dist: Tensor


class TrajLaneTopology(NamedTuple):
    """Per trajectory, the M gathered lanes.

    idx (B, A, K, M) int64 lane indices; feat (B, A, K, M, TL_FEATURES) lambda(i <- k) in frame i;
    dist (B, A, K, M) d_ik metres; lanes_local (B, A, K, M, P, 2) lane points in frame i.
    """

    idx: Tensor
    feat: Tensor
    dist: Tensor
    lanes_local: Tensor


def _onehot(idx: Tensor, n: int) -> Tensor:
    """(...,) int64 -> (..., n) float one-hot (exports as Equal + Cast)."""
    return (torch.arange(n, device=idx.device) == idx.unsqueeze(-1)).float()


def traj_traj(traj: Tensor, origin: Tensor, rot: Tensor, dt: float) -> TrajTrajTopology:
    """Soft-braid topology between trajectories of the same mode.

    Args:
        traj: (B, A, K, T, 2) scene frame.
        origin: (B, A, 2) present positions; rot: (B, A, 2, 2) R(theta_i).
        dt: step, seconds.

    Returns:
        sigma(i <- j) = [v_i, v_j, a_i, a_j at t_ij, d_ij, cos/sin theta_ij], all in frame i, where
        t_ij = argmin_t ||y_i(t) - y_j(t)|| (first index on ties).
    """
    v, a = velocity_acceleration(traj, origin.unsqueeze(2), dt)
    g, v, a = (x.transpose(1, 2) for x in (traj, v, a))  # (B, K, A, T, 2)
    diff = g.unsqueeze(2) - g.unsqueeze(3)  # (B, K, i, j, T, 2): y_j(t) - y_i(t)
    dist_t = safe_norm(diff)  # (B, K, A, A, T)
    t_ij = torch.argmin(dist_t, -1, keepdim=True)  # (B, K, A, A, 1), first index on ties
    d = torch.gather(dist_t, -1, t_ij).squeeze(-1)
    idx2 = t_ij.unsqueeze(-1).expand(*t_ij.shape, 2)  # (B, K, A, A, 1, 2)
    delta = torch.gather(diff, -2, idx2).squeeze(-2)  # P_ji - P_ij, scene frame
    n = g.shape[2]

    def gather_i(x: Tensor) -> Tensor:  # x (B, K, A, T, 2) at t_ij of agent i -> (B, K, A, A, 2)
        return torch.gather(x.unsqueeze(3).expand(-1, -1, -1, n, -1, -1), -2, idx2).squeeze(-2)

    def gather_j(x: Tensor) -> Tensor:  # ... of agent j
        return torch.gather(x.unsqueeze(2).expand(-1, -1, n, -1, -1, -1), -2, idx2).squeeze(-2)

    rot_i = rot[:, None, :, None]  # (B, 1, i, 1, 2, 2)
    parts = [gather_i(v), gather_j(v), gather_i(a), gather_j(a)]
    parts = [rotate_inv(p, rot_i) for p in parts]
    theta = soft_direction(rotate_inv(delta, rot_i), DIRECTION_SCALE)
    return TrajTrajTopology(torch.cat([*parts, d.unsqueeze(-1), theta], -1), d)


def braid_mask(traj: Tensor, eps: float) -> Tensor:
    """BeTop braid relation, symmetric, with self: (B, A, K, T, 2) scene frame -> (B, K, A, A) bool.

    True where ||y_i(t_i) - y_j(t_j)|| < eps for some t_i != t_j (sigma(i<-j) or sigma(j<-i)), or i == j.
    """
    g = traj.transpose(1, 2)  # (B, K, A, T, 2)
    sq = (g * g).sum(-1)  # (B, K, A, T)
    cross = torch.einsum("bkitc,bkjsc->bkijts", g, g)
    d2 = sq[:, :, :, None, :, None] + sq[:, :, None, :, None, :] - 2.0 * cross  # (B, K, i, j, t, s)
    steps = g.shape[-2]
    t = torch.arange(steps, device=traj.device)
    off_diag = t.unsqueeze(-1) != t  # t_i != t_j
    close = ((d2 < eps * eps) & off_diag).flatten(-2).any(-1)
    ids = torch.ones_like(g[0, 0, :, 0, 0]).cumsum(0)  # (A,), traced with a dynamic A
    return close | (ids.unsqueeze(-1) == ids)


def relative_pose(origin: Tensor, rot: Tensor) -> Tensor:
    """Present pose of agent j in frame i: (B, A, 2), (B, A, 2, 2) -> (B, A, A, POSE_FEATURES)."""
    pos = rotate_inv(origin.unsqueeze(1) - origin.unsqueeze(2), rot.unsqueeze(2))  # (B, i, j, 2)
    heading_j = rot[..., 0].unsqueeze(1)  # (B, 1, j, 2): (cos, sin) theta_j
    rel = rotate_inv(heading_j, rot.unsqueeze(2))  # (cos, sin) of theta_j - theta_i
    return torch.cat([pos, rel], -1)


def preselect_lanes(traj: Tensor, lanes: Tensor, lane_mask: Tensor, k: int, stride: int) -> Tensor:
    """Cheap top-k nearest lanes per trajectory (subsampled waypoints vs subsampled lane points).

    Args:
        traj: (B, A, K, T, 2) scene frame; lanes: (B, L, P, 2) scene frame; lane_mask: (B, L) bool.
        k: lanes kept (needs L >= k; the network pads lanes to guarantee it); stride: subsampling step.

    Returns:
        (B, A, K, k) int64 lane indices, nearest first; padded lanes rank last.
    """
    steps, points = traj.shape[-2], lanes.shape[-2]
    t_idx = torch.tensor(sorted({*range(0, steps, stride), steps - 1}), device=traj.device)
    p_idx = torch.tensor(sorted({0, points // 2, points - 1}), device=traj.device)
    w = traj.index_select(-2, t_idx).flatten(1, 3)  # (B, A*K*Ts, 2)
    p = lanes.index_select(-2, p_idx)  # (B, L, Ps, 2)
    pf = p.flatten(1, 2)  # (B, L*Ps, 2)
    # Exact (no |a|^2 + |b|^2 - 2ab cancellation, so ties resolve identically); x and y apart because a
    # broadcast over a trailing axis of 2 is slow in onnxruntime.
    dx = w[..., 0].unsqueeze(2) - pf[..., 0].unsqueeze(1)  # (B, A*K*Ts, L*Ps)
    dy = w[..., 1].unsqueeze(2) - pf[..., 1].unsqueeze(1)
    d2 = dx * dx + dy * dy
    d2 = d2.unflatten(2, (-1, p.shape[2])).amin(-1)  # (B, A*K*Ts, L); -1 keeps A, L dynamic in ONNX
    d2 = d2.unflatten(1, (-1, traj.shape[2], t_idx.shape[0])).amin(3)  # (B, A, K, L)
    d2 = d2.masked_fill(~lane_mask[:, None, None, :], 1e12)
    # Successive lanes share end points, so exact ties are common: break them by lane index, the same way
    # for any padding (top-k alone resolves ties differently for different L).
    rank = torch.ones_like(lane_mask, dtype=d2.dtype).cumsum(-1)  # (B, L): 1..L, traced with dynamic L
    d2 = d2 + 1e-6 * rank[:, None, None, :]
    return torch.topk(d2, k, dim=-1, largest=False, sorted=True).indices


def gather_lanes(lanes: Tensor, idx: Tensor) -> Tensor:
    """lanes (B, L, ...) and idx (B, A, K, M) -> (B, A, K, M, ...)."""
    flat = idx.flatten(1)  # (B, A*K*M)
    if lanes.dim() == 2:
        return torch.gather(lanes, 1, flat).unflatten(1, (-1, *idx.shape[2:]))
    tail = lanes.shape[2:]
    src = lanes.flatten(2)
    out = torch.gather(src, 1, flat.unsqueeze(-1).expand(-1, -1, src.shape[-1]))
    return out.unflatten(1, (-1, *idx.shape[2:])).unflatten(-1, tail)


def point_to_polyline(points: Tensor, lines: Tensor) -> tuple[Tensor, Tensor]:
    """Distances and closest points from waypoints to lane polylines.

    Args:
        points: (..., T, 2); lines: (..., P, 2), same leading axes.

    Returns:
        dist (..., T, P-1) to each segment, closest (..., T, P-1, 2) point on each segment.
    """
    a, b = lines[..., :-1, :].unsqueeze(-3), lines[..., 1:, :].unsqueeze(-3)  # (..., 1, S, 2)
    ab = b - a
    ap = points.unsqueeze(-2) - a  # (..., T, S, 2)
    u = ((ap * ab).sum(-1) / torch.clamp_min((ab * ab).sum(-1), 1e-9)).clamp(0.0, 1.0)
    closest = a + u.unsqueeze(-1) * ab
    return safe_norm(points.unsqueeze(-2) - closest), closest


def traj_lane(
    traj: Tensor,
    origin: Tensor,
    rot: Tensor,
    lanes: Tensor,
    lane_mask: Tensor,
    k: int,
    stride: int,
    dt: float,
) -> TrajLaneTopology:
    """Soft-braid topology between each trajectory and its k pre-selected lanes.

    Args:
        traj: (B, A, K, T, 2) scene frame; origin (B, A, 2); rot (B, A, 2, 2);
        lanes: (B, L, P, 2) scene frame; lane_mask: (B, L).

    Returns:
        lambda(i <- k) = [v_i, a_i at t_ik, d_ik, cos/sin theta_ik] in frame i, where t_ik is the step
        whose waypoint C_ik is closest to lane k and theta_ik the direction from C_ik to the lane.
    """
    idx = preselect_lanes(traj, lanes, lane_mask, k, stride)
    sel = gather_lanes(lanes, idx)  # (B, A, K, M, P, 2)
    steps, points = traj.shape[-2], sel.shape[-2]
    # t_ik from waypoint-to-lane-point distances (no (T, segment) expansion), then the exact
    # point-to-polyline distance for that waypoint only.
    dx = traj[..., 0][:, :, :, None, :, None] - sel[..., 0].unsqueeze(-2)  # (B, A, K, M, T, P), exact
    dy = traj[..., 1][:, :, :, None, :, None] - sel[..., 1].unsqueeze(-2)
    d2 = dx * dx + dy * dy
    t_star = torch.div(torch.argmin(d2.flatten(-2), -1), points, rounding_mode="floor")  # (B, A, K, M)
    onehot_t = _onehot(t_star, steps)  # (B, A, K, M, T)
    way_pt = torch.einsum("bakmt,baktc->bakmc", onehot_t, traj)
    dist, closest = point_to_polyline(way_pt.unsqueeze(-2), sel)  # (B, A, K, M, 1, S)
    onehot_s = _onehot(torch.argmin(dist[..., 0, :], -1), dist.shape[-1])  # first segment wins ties
    d = (dist[..., 0, :] * onehot_s).sum(-1)
    lane_pt = (closest[..., 0, :, :] * onehot_s.unsqueeze(-1)).sum(-2)  # (B, A, K, M, 2)
    v, a = velocity_acceleration(traj, origin[:, :, None], dt)  # (B, A, K, T, 2)
    v_t = torch.einsum("bakmt,baktc->bakmc", onehot_t, v)
    a_t = torch.einsum("bakmt,baktc->bakmc", onehot_t, a)
    rot_i = rot[:, :, None, None]  # (B, A, 1, 1, 2, 2)
    theta = soft_direction(rotate_inv(lane_pt - way_pt, rot_i), DIRECTION_SCALE)
    feat = torch.cat([rotate_inv(v_t, rot_i), rotate_inv(a_t, rot_i), d.unsqueeze(-1), theta], -1)
    local = rotate_inv(sel - origin[:, :, None, None, None], rot_i.unsqueeze(-3))
    return TrajLaneTopology(idx, feat, d, local)
