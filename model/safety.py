"""Safety figures of predicted worlds: box collisions between agents and waypoints off every lane.

Shapes: B scenes, A agents, K worlds, T future steps, L lanes, P points per lane, C lane attributes.
Everything in the scene frame, metres. Vectorised numpy, chunked so memory stays bounded.

Collision rate (`collision_counts` / `collision_rate`):
    Each agent is an oriented box (length x width) centred on its predicted position. Its heading at step t is
    the direction of the displacement into step t (forward difference at t = 0); where that displacement is
    shorter than `MIN_DISPLACEMENT` the previous heading is kept; before the first such displacement the
    given present heading is used (or, without one, the first heading found later; 0 if the agent never
    moves). A pair (i < j, both valid) collides in world k if the two boxes overlap (separating-axis test,
    touching counts as overlap) at some step t of that world. The rate is
        total colliding (scene, world, pair) triples / total (scene, world, pair) triples.
    Applied to the GT as (B, A, 1, T, 2) it gives the reference rate.

Off-lane rate (`offlane_counts` / `offlane_rate`):
    A predicted waypoint is off-lane if, for every valid lane, its distance to that lane's centerline
    polyline is greater than half of that lane's width. The rate is off-lane waypoints / all waypoints of the
    valid agents, over all worlds and steps. A scene without a valid lane has all its waypoints off-lane.
"""

from __future__ import annotations

import numpy as np

from model.io_spec import LANE_ATTRS

MIN_DISPLACEMENT: float = 0.1  # metres; shorter steps keep the previous heading
CHUNK_ELEMENTS: int = 1 << 21  # elements of the largest intermediate array of a chunk (16 MiB float64)


def displacement_heading(traj: np.ndarray, heading0: np.ndarray | None = None) -> np.ndarray:
    """Heading of every step from the displacement direction.

    Args:
        traj: (..., T, 2) positions, metres.
        heading0: (...,) present heading used until the first displacement >= MIN_DISPLACEMENT.
    Returns:
        (..., T) radians.
    """
    d = np.diff(traj, axis=-2)  # (..., T-1, 2)
    d = np.concatenate([d[..., :1, :], d], axis=-2) if d.shape[-2] else np.zeros_like(traj)
    raw = np.arctan2(d[..., 1], d[..., 0])
    moving = np.linalg.norm(d, axis=-1) >= MIN_DISPLACEMENT
    steps = np.arange(traj.shape[-2])
    last = np.maximum.accumulate(np.where(moving, steps, -1), axis=-1)
    filled = np.take_along_axis(raw, np.maximum(last, 0), axis=-1)
    if heading0 is None:
        first = np.take_along_axis(raw, moving.argmax(axis=-1)[..., None], axis=-1)
        start = np.where(moving.any(axis=-1, keepdims=True), first, 0.0)
    else:
        start = np.broadcast_to(np.asarray(heading0, dtype=raw.dtype)[..., None], raw.shape)
    return np.where(last >= 0, filled, start)


def box_corners(center: np.ndarray, heading: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Oriented box corners, in order around the box.

    center (..., 2), heading (...,) rad, size (..., 2) length/width -> (..., 4, 2).
    """
    c, s = np.cos(heading), np.sin(heading)
    fwd = np.stack([c, s], axis=-1) * (size[..., 0:1] / 2)
    left = np.stack([-s, c], axis=-1) * (size[..., 1:2] / 2)
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=center.dtype)
    return center[..., None, :] + signs[:, 0:1] * fwd[..., None, :] + signs[:, 1:2] * left[..., None, :]


def boxes_overlap(corners_a: np.ndarray, corners_b: np.ndarray) -> np.ndarray:
    """Exact separating-axis overlap test of convex quadrilaterals (rectangles).

    Args:
        corners_a, corners_b: (..., 4, 2) corners in order around the box.
    Returns:
        (...,) bool, True where the boxes overlap or touch.
    """
    edges = np.concatenate(
        [corners_a[..., 1:3, :] - corners_a[..., 0:2, :], corners_b[..., 1:3, :] - corners_b[..., 0:2, :]],
        axis=-2,
    )  # (..., 4, 2): two edge directions of each rectangle
    axes = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    pa = (axes[..., :, None, :] * corners_a[..., None, :, :]).sum(-1)  # (..., 4 axes, 4 corners)
    pb = (axes[..., :, None, :] * corners_b[..., None, :, :]).sum(-1)
    separated = (pa.max(-1) < pb.min(-1)) | (pb.max(-1) < pa.min(-1))
    return ~separated.any(axis=-1)


def collision_counts(
    pred: np.ndarray, size: np.ndarray, agent_mask: np.ndarray, heading0: np.ndarray | None = None
) -> tuple[int, int]:
    """Colliding and total (scene, world, pair) triples; see the module docstring.

    Only the (pair, step)s whose centres are within the sum of the circumscribed radii go through the exact
    separating-axis test (boxes farther apart cannot overlap).

    Args:
        pred: (B, A, K, T, 2) predicted worlds; size: (B, A, 2) length, width; agent_mask: (B, A) bool;
        heading0: (B, A) present heading (rad) or None.
    Returns:
        (colliding, total) integer counts.
    """
    b, a, k, t, _ = pred.shape
    h0 = None if heading0 is None else np.broadcast_to(heading0[:, :, None], (b, a, k))
    heading = displacement_heading(pred, h0)  # (B, A, K, T)
    radius = 0.5 * np.hypot(size[..., 0], size[..., 1])  # (B, A)
    i, j = np.triu_indices(a, 1)
    valid = agent_mask[:, i] & agent_mask[:, j]  # (B, P)
    chunk = max(1, CHUNK_ELEMENTS // max(1, b * k * t * 2))
    colliding = 0
    for start in range(0, i.size, chunk):
        ii, jj, ok = i[start : start + chunk], j[start : start + chunk], valid[:, start : start + chunk]
        gap2 = ((pred[:, ii] - pred[:, jj]) ** 2).sum(-1)  # (B, P, K, T)
        reach2 = ((radius[:, ii] + radius[:, jj]) ** 2)[..., None, None]
        bb, pp, kk, tt = np.nonzero((gap2 <= reach2) & ok[..., None, None])
        ia, ib = ii[pp], jj[pp]
        ca = box_corners(pred[bb, ia, kk, tt], heading[bb, ia, kk, tt], size[bb, ia])
        cb = box_corners(pred[bb, ib, kk, tt], heading[bb, ib, kk, tt], size[bb, ib])
        hit = boxes_overlap(ca, cb)
        pairs = np.zeros((b, ii.size, k), dtype=bool)
        pairs[bb[hit], pp[hit], kk[hit]] = True
        colliding += int(pairs.sum())
    return colliding, int(valid.sum()) * k


def collision_rate(
    pred: np.ndarray, size: np.ndarray, agent_mask: np.ndarray, heading0: np.ndarray | None = None
) -> float:
    """Colliding pairs / pairs over all scenes and worlds (NaN when there is no pair)."""
    colliding, total = collision_counts(pred, size, agent_mask, heading0)
    return colliding / total if total else float("nan")


def polyline_sqdist(points: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """Squared distance of points (N, 2) to polylines (N, P, 2), point n to line n: (N,) m^2."""
    ax, ay = lines[:, :-1, 0], lines[:, :-1, 1]  # (N, P-1) segment starts
    abx, aby = lines[:, 1:, 0] - ax, lines[:, 1:, 1] - ay
    apx, apy = points[:, 0:1] - ax, points[:, 1:2] - ay
    u = np.clip((apx * abx + apy * aby) / np.maximum(abx * abx + aby * aby, 1e-12), 0.0, 1.0)
    return ((apx - u * abx) ** 2 + (apy - u * aby) ** 2).min(-1)


def offlane_counts(
    pred: np.ndarray,
    lanes: np.ndarray,
    lane_attr: np.ndarray,
    lane_mask: np.ndarray,
    agent_mask: np.ndarray,
) -> tuple[int, int]:
    """Off-lane and total waypoints; see the module docstring.

    Only the (waypoint, lane) pairs where the waypoint lies in the lane's bounding box grown by half the
    width get the exact point-to-polyline distance (a waypoint outside that box cannot be on the lane).

    Args:
        pred: (B, A, K, T, 2); lanes: (B, L, P, 2) centerlines; lane_attr: (B, L, C) with the "width"
        column of `LANE_ATTRS`; lane_mask: (B, L) bool; agent_mask: (B, A) bool.
    Returns:
        (off_lane, total) integer counts.
    """
    b, _, k, t, _ = pred.shape
    n_pts = lanes.shape[2]
    half = lane_attr[..., LANE_ATTRS.index("width")].astype(np.float64) / 2  # (B, L)
    lanes = lanes.astype(np.float64)
    lo = (lanes.min(axis=2) - half[..., None])[:, None]  # (B, 1, L, 2)
    hi = (lanes.max(axis=2) + half[..., None])[:, None]
    point_valid = np.repeat(agent_mask, k * t, axis=1)  # (B, A*K*T), agent-major
    order = np.argsort(~point_valid, axis=1, kind="stable")[:, : int(point_valid.sum(1).max(initial=0))]
    points = np.take_along_axis(pred.reshape(b, -1, 2), order[..., None], axis=1).astype(np.float64)
    point_valid = np.take_along_axis(point_valid, order, axis=1)  # valid points first, padding cut
    chunk = max(1, CHUNK_ELEMENTS // max(1, b * lanes.shape[1] * 2))
    cand_chunk = max(1, CHUNK_ELEMENTS // (n_pts * 4))  # candidate (waypoint, lane) pairs per pass
    off = 0
    for start in range(0, points.shape[1], chunk):
        pts = points[:, start : start + chunk]  # (B, N, 2)
        px, py = pts[:, :, None, 0], pts[:, :, None, 1]  # (B, N, 1)
        box = (px >= lo[..., 0]) & (px <= hi[..., 0]) & (py >= lo[..., 1]) & (py <= hi[..., 1])  # (B, N, L)
        box &= lane_mask[:, None]
        on = np.zeros(pts.shape[:2], dtype=bool)
        bb, nn, ll = np.nonzero(box)
        for c in range(0, bb.size, cand_chunk):
            sl = slice(c, c + cand_chunk)
            sq = polyline_sqdist(pts[bb[sl], nn[sl]], lanes[bb[sl], ll[sl]])
            hit = sq <= half[bb[sl], ll[sl]] ** 2
            on[bb[sl][hit], nn[sl][hit]] = True
        off += int((~on & point_valid[:, start : start + chunk]).sum())
    return off, int(point_valid.sum())


def offlane_rate(
    pred: np.ndarray,
    lanes: np.ndarray,
    lane_attr: np.ndarray,
    lane_mask: np.ndarray,
    agent_mask: np.ndarray,
) -> float:
    """Off-lane waypoints / waypoints of valid agents (NaN when there is no valid agent)."""
    off, total = offlane_counts(pred, lanes, lane_attr, lane_mask, agent_mask)
    return off / total if total else float("nan")
