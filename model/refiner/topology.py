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
import torch.nn.functional as F
from torch import Tensor

from model.nn.geometry import (
    heading_vector,
    rotate_inv,
    rotate_inv_parts,
    soft_direction,
    to_frame,
    velocity_acceleration,
)
from model.nn.select import smallest_k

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

    idx (B, A, K', M) int64 lane indices; feat (B, A, K, M, TL_FEATURES) lambda(i <- k) in frame i;
    dist (B, A, K, M) d_ik metres; lanes_local (B, A, K', M, P, 2) lane points in frame i;
    attr (B, A, K', M, C) lane attributes; valid (B, A, K', M) real (not padded) lanes. K' = K, or 1 when the
    lanes are chosen once per agent (from its present position) and broadcast over its modes.
    """

    idx: Tensor
    feat: Tensor
    dist: Tensor
    lanes_local: Tensor
    attr: Tensor
    valid: Tensor


def _onehot(idx: Tensor, n: int, like: Tensor) -> Tensor:
    """(...,) int64 -> (..., n) one-hot of `like`'s dtype (exports as Equal + Cast)."""
    return (torch.arange(n, device=idx.device) == idx.unsqueeze(-1)).to(like.dtype)


def kinematics(traj: Tensor, origin: Tensor, dt: float) -> Tensor:
    """Positions, velocities and accelerations side by side, computed once per iteration for T-T and T-L.

    Args:
        traj: (B, A, K, T, 2) scene frame; origin: (B, A, 2) present positions; dt: step, seconds.

    Returns:
        (B, A, K, T, 6) scene frame: [x, y, v_x, v_y, a_x, a_y] (`model.nn.geometry.velocity_acceleration`).
    """
    v, a = velocity_acceleration(traj, origin.unsqueeze(2), dt)
    return torch.cat([traj, v, a], -1)


def _at_step(onehot: Tensor, x: Tensor) -> Tensor:
    """Select one step by a one-hot (..., N, T) from x (..., T, C) -> (..., N, C); a MatMul, exact (one 1)."""
    return torch.matmul(onehot, x)


# channels of [i's kinematics, j's kinematics] (`kinematics` order, twice) holding v_i, v_j, a_i, a_j: x, then y
_TT_MOTION = (2, 8, 4, 10, 3, 9, 5, 11)
# [x of (v_i, v_j, a_i, a_j, P), y of the same] -> the five as (x, y) pairs
_TT_INTERLEAVE = (0, 5, 1, 6, 2, 7, 3, 8, 4, 9)


def traj_traj(kin: Tensor, rot: Tensor) -> TrajTrajTopology:
    """Soft-braid topology between trajectories of the same mode.

    Args:
        kin: (B, A, K, T, 6) scene-frame positions, velocities, accelerations (`kinematics`).
        rot: (B, A, ROTATION_DIM) R(theta_i) (`model.nn.geometry.rotation`).

    Returns:
        sigma(i <- j) = [v_i, v_j, a_i, a_j at t_ij, d_ij, cos/sin theta_ij], all in frame i, where
        t_ij = argmin_t ||y_i(t) - y_j(t)|| (first index on ties). The distances are symmetric, so t_ij = t_ji
        and every quantity of j at t_ij is the transpose of the same quantity of i: one (i, j, T) distance
        tensor per component, one step selection, no (i, j, T, 2) gathers.
    """
    k = kin.transpose(1, 2)  # (B, K, A, T, 6)
    gx, gy = k[..., 0], k[..., 1]  # (B, K, A, T)
    dx = gx.unsqueeze(2) - gx.unsqueeze(3)  # (B, K, i, j, T): x_j(t) - x_i(t)
    dy = gy.unsqueeze(2) - gy.unsqueeze(3)
    dist_t = torch.sqrt(torch.clamp_min(dx * dx + dy * dy, 1e-12))  # safe_norm, per component
    d = dist_t.amin(-1)  # (B, K, A, A)
    onehot = _onehot(torch.argmin(dist_t, -1), dist_t.shape[-1], dist_t)  # (B, K, i, j, T), first index on ties
    at_i = _at_step(onehot, k)  # (B, K, i, j, 6): i's x, y, v_x, v_y, a_x, a_y at t_ij
    at_j = at_i.transpose(2, 3)  # agent j's, at t_ji = t_ij
    both = torch.cat([at_i, at_j], -1)  # (B, K, i, j, 12)
    channels = torch.tensor(_TT_MOTION, device=kin.device)
    mx, my = both.index_select(-1, channels).split(4, -1)  # [v_i, v_j, a_i, a_j]: x components, then y
    px, py = (at_j[..., :2] - at_i[..., :2]).split(1, -1)  # P_ji - P_ij, scene frame
    # one rotation into frame i, on separate components (`rotate_inv_parts`): (B, K, i, j, 5) each
    lx, ly = rotate_inv_parts(torch.cat([mx, px], -1), torch.cat([my, py], -1), rot[:, None, :, None])
    pairs = torch.tensor(_TT_INTERLEAVE, device=kin.device)
    local = torch.cat([lx, ly], -1).index_select(-1, pairs)  # v_i, v_j, a_i, a_j, P as (x, y) pairs
    theta = soft_direction(local[..., 8:], DIRECTION_SCALE)
    return TrajTrajTopology(torch.cat([local[..., :8], d.unsqueeze(-1), theta], -1), d)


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
    """Present pose of agent j in frame i: (B, A, 2), (B, A, ROTATION_DIM) -> (B, A, A, POSE_FEATURES)."""
    pos = rotate_inv(origin.unsqueeze(1) - origin.unsqueeze(2), rot.unsqueeze(2))  # (B, i, j, 2)
    heading_j = heading_vector(rot).unsqueeze(1)  # (B, 1, j, 2): (cos, sin) theta_j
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
    px, py = p.flatten(1, 2).transpose(1, 2).split(1, 1)  # (B, 1, L*Ps) each
    wx, wy = w.split(1, -1)  # (B, A*K*Ts, 1) each: one Split, where indexing and unsqueezing took five kernels
    # Exact (no |a|^2 + |b|^2 - 2ab cancellation, so ties resolve identically); x and y apart because a
    # broadcast over a trailing axis of 2 is slow in onnxruntime.
    dx = wx - px  # (B, A*K*Ts, L*Ps)
    dy = wy - py
    d2 = dx * dx + dy * dy
    d2 = d2.unflatten(2, (-1, p.shape[2])).amin(-1)  # (B, A*K*Ts, L); -1 keeps A, L dynamic in ONNX
    d2 = d2.unflatten(1, (-1, traj.shape[2], t_idx.shape[0])).amin(3)  # (B, A, K, L)
    d2 = d2.masked_fill(~lane_mask[:, None, None, :], 1e12)
    # Successive lanes share end points, so exact ties are common: `smallest_k` breaks them by lane index, the
    # same way for any padding and in onnxruntime.
    return smallest_k(d2, k)[1]


class Lanes(NamedTuple):
    """A scene's lanes plus `pad` masked dummy lanes (so that every top-k is defined for any L >= 0):
    points (B, L + pad, P, 2) scene frame, mask (B, L + pad) bool, and per lane [x of its P points, y of its P
    points, attributes, mask] packed (B, L + pad, 2P + C + 1), so that one gather fetches everything about a
    selection of lanes, with the coordinates already apart (onnxruntime is slow on trailing axes of 2)."""

    points: Tensor
    mask: Tensor
    packed: Tensor


class LaneSelection(NamedTuple):
    """Gathered lanes: x, y (..., M, P) scene-frame coordinates of their points, attr (..., M, C), valid (..., M)."""

    x: Tensor
    y: Tensor
    attr: Tensor
    valid: Tensor


def lane_table(points: Tensor, attr: Tensor, mask: Tensor, pad: int) -> Lanes:
    """points (B, L, P, 2), attr (B, L, C), mask (B, L) -> `Lanes` with `pad` dummy lanes appended."""

    flag = mask.unsqueeze(-1).to(attr.dtype)
    packed = F.pad(torch.cat([points[..., 0], points[..., 1], attr, flag], -1), (0, 0, 0, pad))
    # two Pads in all (points, the packed table); the padded mask is the packed table's flag column
    return Lanes(F.pad(points, (0, 0, 0, 0, 0, pad)), packed[..., -1] > 0.5, packed)


def gather_lanes(table: Tensor, idx: Tensor) -> Tensor:
    """table (B, L, F) and idx (B, A, K, M) -> (B, A, K, M, F)."""
    flat = idx.flatten(1)  # (B, A*K*M)
    out = torch.gather(table, 1, flat.unsqueeze(-1).expand(-1, -1, table.shape[-1]))
    return out.unflatten(1, (-1, *idx.shape[2:]))  # -1 keeps A dynamic in ONNX


def select_lanes(lanes: Lanes, idx: Tensor) -> LaneSelection:
    """The lanes of `idx` (B, A, K, M) with one gather: x, y (B, A, K, M, P), attr, valid."""
    g = gather_lanes(lanes.packed, idx)
    n = lanes.points.shape[-2]
    return LaneSelection(g[..., :n], g[..., n : 2 * n], g[..., 2 * n : -1], g[..., -1] > 0.5)


def point_to_polyline(px: Tensor, py: Tensor, lx: Tensor, ly: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Distances and closest points from one point to each segment of a polyline, components apart.

    Args:
        px, py: (..., 1) the point; lx, ly: (..., P) the polyline's points, same leading axes.

    Returns:
        dist (..., P-1) to each segment; cx, cy (..., P-1) the closest point on each segment.
    """
    ax, ay = lx[..., :-1], ly[..., :-1]
    abx, aby = lx[..., 1:] - ax, ly[..., 1:] - ay
    apx, apy = px - ax, py - ay
    u = ((apx * abx + apy * aby) / torch.clamp_min(abx * abx + aby * aby, 1e-9)).clamp(0.0, 1.0)
    cx, cy = ax + u * abx, ay + u * aby
    dx, dy = px - cx, py - cy
    return torch.sqrt(torch.clamp_min(dx * dx + dy * dy, 1e-12)), cx, cy


def closest_steps(traj: Tensor, lx: Tensor, ly: Tensor, search_stride: int = 1) -> Tensor:
    """t_ik: per trajectory and gathered lane, the first step whose waypoint is nearest to a lane point.

    Args:
        traj: (B, A, K, T, 2) scene frame; lx, ly: (B, A, K', M, P) the gathered lanes' point coordinates (K' = K,
            or 1: one set of lanes for all modes of an agent).
        search_stride: 1 = every step (exact); s > 1 = every s-th step first, then the 2s - 1 steps around the
            best of those (cheaper; differs only where the distance has two separate minima over time).

    Returns:
        (B, A, K, M) int64.
    """
    steps, m, points = traj.shape[-2], lx.shape[-2], lx.shape[-1]
    sx, sy = lx.flatten(-2).unsqueeze(-2), ly.flatten(-2).unsqueeze(-2)  # (B, A, K, 1, M*P)
    coarse = traj[..., ::search_stride, :]
    # distances laid out (T, M * P) (contiguous inner span), min over P, then the first T reaching it (= the
    # flat (T, P) argmin's step)
    dx = coarse[..., 0].unsqueeze(-1) - sx  # (B, A, K, T', M*P), exact
    dy = coarse[..., 1].unsqueeze(-1) - sy
    best = torch.argmin((dx * dx + dy * dy).unflatten(-1, (m, points)).amin(-1), -2)  # (B, A, K, M)
    if search_stride <= 1:
        return best
    offsets = torch.arange(1 - search_stride, search_stride, device=traj.device)  # (W,)
    cand = torch.clamp(best.unsqueeze(-1) * search_stride + offsets, 0, steps - 1)  # (B, A, K, M, W), ascending
    way = torch.gather(traj, 3, cand.flatten(-2).unsqueeze(-1).expand(-1, -1, -1, -1, 2))  # (B, A, K, M*W, 2)
    way = way.unflatten(3, (m, -1))  # (B, A, K, M, W, 2)
    ex = way[..., 0].unsqueeze(-1) - lx.unsqueeze(-2)  # (B, A, K, M, W, P)
    ey = way[..., 1].unsqueeze(-1) - ly.unsqueeze(-2)
    pick = torch.argmin((ex * ex + ey * ey).amin(-1), -1, keepdim=True)  # (B, A, K, M, 1)
    return torch.gather(cand, -1, pick)[..., 0]


def traj_lane(
    kin: Tensor, origin: Tensor, rot: Tensor, lanes: Lanes, k: int, stride: int, search_stride: int = 1
) -> TrajLaneTopology:
    """Soft-braid topology between each trajectory and its k pre-selected lanes.

    Args:
        kin: (B, A, K, T, 6) scene-frame positions, velocities, accelerations (`kinematics`);
        origin (B, A, 2); rot (B, A, ROTATION_DIM); lanes: the scene's `lane_table`; k lanes per trajectory,
        pre-selected on every `stride`-th waypoint (0: from the present position, once per agent, so the gathered
        lanes and their points in frame i are (B, A, 1, M, ...)); search_stride: `closest_steps`.

    Returns:
        lambda(i <- k) = [v_i, a_i at t_ik, d_ik, cos/sin theta_ik] in frame i, where t_ik is the step
        whose waypoint C_ik is closest to lane k and theta_ik the direction from C_ik to the lane.
    """
    traj = kin[..., :2]
    if stride > 0:
        idx = preselect_lanes(traj, lanes.points, lanes.mask, k, stride)
    else:  # from each agent's present position: one set of lanes per agent (a mode axis of 1), for all its modes
        idx = preselect_lanes(origin[:, :, None, None], lanes.points, lanes.mask, k, 1)
    chosen = select_lanes(lanes, idx)
    lx, ly = chosen.x, chosen.y  # (B, A, K', M, P)
    # t_ik from waypoint-to-lane-point distances, then the exact point-to-polyline distance for that waypoint only
    onehot_t = _onehot(closest_steps(traj, lx, ly, search_stride), traj.shape[-2], traj)  # (B, A, K, M, T)
    at = _at_step(onehot_t, kin)  # (B, A, K, M, 6): C_ik, v_i, a_i at t_ik
    wx, wy = at[..., 0:1], at[..., 1:2]
    dist, cx, cy = point_to_polyline(wx, wy, lx, ly)  # (B, A, K, M, S)
    onehot_s = _onehot(torch.argmin(dist, -1), dist.shape[-1], dist)  # first segment wins ties
    d = (dist * onehot_s).sum(-1)
    to_lane = torch.stack([(cx * onehot_s).sum(-1), (cy * onehot_s).sum(-1)], -1) - at[..., :2]  # (B, A, K, M, 2)
    rot_i = rot[:, :, None, None, None]  # (B, A, 1, 1, 1, ROTATION_DIM)
    motion = at[..., 2:].unflatten(-1, (2, 2))  # v_i, a_i (B, A, K, M, 2, 2)
    local = rotate_inv(torch.cat([motion, to_lane.unsqueeze(-2)], -2), rot_i)  # one rotation
    theta = soft_direction(local[..., 2, :], DIRECTION_SCALE)
    feat = torch.cat([local[..., :2, :].flatten(-2), d.unsqueeze(-1), theta], -1)
    lanes_local = to_frame(lx, ly, origin[:, :, None, None], rot[:, :, None, None])  # (B, A, K', M, P, 2)
    return TrajLaneTopology(idx, feat, d, lanes_local, chosen.attr, chosen.valid)
