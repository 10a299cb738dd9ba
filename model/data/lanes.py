"""Lane pieces: centerlines cut into pieces of at most LANE_MAX_LENGTH, resampled to LANE_POINTS points.

Map side (`build_lane_set`) is shared by the INTERACTION (lanelet2) and Argoverse 2 readers; scene side
(`select_lanes`) picks, per scene, the lanes near the context agents.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from model.data.polyline import cut_and_resample, num_pieces
from model.io_spec import LANE_ATTRS, LANE_MAX_LENGTH, LANE_POINTS

SUBTYPES: tuple[str, ...] = ("road", "highway", "other")


@dataclass(frozen=True)
class LaneFlags:
    """Per-centerline attributes before cutting (subtype is one of SUBTYPES)."""

    one_way: bool
    intersection: bool
    subtype: str


@dataclass(frozen=True)
class LaneSet:
    """All lane pieces of one map, in the map frame.

    Attributes:
        points: (N, P, 2) float32, map frame (metres).
        attr: (N, C) float32, columns per `model.io_spec.LANE_ATTRS`.
        source_id: (N,) int64, id of the lanelet / lane segment each piece was cut from.
    """

    points: np.ndarray
    attr: np.ndarray
    source_id: np.ndarray

    @property
    def num_lanes(self) -> int:
        return int(self.points.shape[0])


def attr_row(width: float, flags: LaneFlags) -> np.ndarray:
    """(C,) float32 attribute vector in `LANE_ATTRS` order."""
    values = {
        "width": width,
        "one_way": float(flags.one_way),
        "intersection": float(flags.intersection),
        **{f"subtype_{s}": float(flags.subtype == s) for s in SUBTYPES},
    }
    return np.array([values[name] for name in LANE_ATTRS], dtype=np.float32)


def lane_pieces(
    center: np.ndarray, left: np.ndarray, right: np.ndarray, flags: LaneFlags
) -> tuple[np.ndarray, np.ndarray]:
    """Cut one centerline (and its bounds, for the width) into pieces.

    Args:
        center, left, right: (N, 2) polylines in the lane direction (map frame).

    Returns:
        points (K, P, 2) float64 and attr (K, C) float32; width = mean left-right distance per piece.
    """
    k = num_pieces(center, LANE_MAX_LENGTH)
    pts = cut_and_resample(center, LANE_MAX_LENGTH, LANE_POINTS)
    lb = cut_and_resample(left, LANE_MAX_LENGTH, LANE_POINTS, pieces=k)
    rb = cut_and_resample(right, LANE_MAX_LENGTH, LANE_POINTS, pieces=k)
    widths = np.linalg.norm(lb - rb, axis=-1).mean(axis=1)
    return pts, np.stack([attr_row(float(w), flags) for w in widths])


def build_lane_set(
    ids: Sequence[int],
    centers: Sequence[np.ndarray],
    lefts: Sequence[np.ndarray],
    rights: Sequence[np.ndarray],
    flags: Sequence[LaneFlags],
) -> LaneSet:
    """Cut every centerline into pieces and stack them into one LaneSet (map frame)."""
    pts, attrs, src = [], [], []
    for i, c, lb, rb, f in zip(ids, centers, lefts, rights, flags, strict=True):
        p, a = lane_pieces(c, lb, rb, f)
        pts.append(p)
        attrs.append(a)
        src.append(np.full(len(p), i, dtype=np.int64))
    if not pts:
        return LaneSet(
            np.zeros((0, LANE_POINTS, 2), np.float32),
            np.zeros((0, len(LANE_ATTRS)), np.float32),
            np.zeros(0, np.int64),
        )
    return LaneSet(np.concatenate(pts).astype(np.float32), np.concatenate(attrs), np.concatenate(src))


def lane_distances(lane_points: np.ndarray, positions: np.ndarray, chunk: int = 512) -> np.ndarray:
    """Distance from each position to each lane (nearest lane point).

    Args:
        lane_points: (N, P, 2) map frame.
        positions: (M, 2) map frame.

    Returns:
        (M, N) float32 distances (metres).
    """
    flat = lane_points.reshape(-1, 2).astype(np.float64)
    n, p = lane_points.shape[:2]
    out = np.empty((len(positions), n), dtype=np.float32)
    for i in range(0, len(positions), chunk):
        d = np.linalg.norm(positions[i : i + chunk, None, :] - flat[None], axis=-1)
        out[i : i + chunk] = d.reshape(-1, n, p).min(axis=2)
    return out


def select_lanes(
    lane_points: np.ndarray, positions: np.ndarray, agent_offsets: np.ndarray, radius: float, cap: int
) -> tuple[np.ndarray, np.ndarray]:
    """Lanes within `radius` of any context agent of each scene, nearest first, at most `cap`.

    Args:
        lane_points: (N, P, 2) map frame.
        positions: (M, 2) present positions of all context agents of W scenes, scene by scene.
        agent_offsets: (W + 1,) start of each scene's agents in `positions`.

    Returns:
        lane_offsets (W + 1,) int64 and lane_idx (sum L,) int32 indices into the N lanes.
    """
    w = len(agent_offsets) - 1
    if lane_points.shape[0] == 0 or w == 0:
        return np.zeros(w + 1, np.int64), np.zeros(0, np.int32)
    d = np.minimum.reduceat(lane_distances(lane_points, positions), agent_offsets[:-1], axis=0)  # (W, N)
    order = np.argsort(d, axis=1, kind="stable")[:, :cap]
    near = np.take_along_axis(d, order, axis=1) <= radius
    counts = near.sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return offsets, order[near].astype(np.int32)
