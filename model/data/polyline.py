"""Polyline helpers: arc length, resampling, cutting into pieces of bounded length (numpy, metres)."""

from __future__ import annotations

import numpy as np


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length of an (N, 2) polyline: (N,), starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def interpolate(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths `s` (M,) along an (N, 2) polyline: (M, 2). `s` is clipped to the polyline."""
    cum = arc_length(points)
    if cum[-1] <= 0.0:
        return np.repeat(points[:1], len(s), axis=0)
    keep = np.concatenate([[True], np.diff(cum) > 0])  # drop duplicate points so `cum` is increasing
    cum, pts = cum[keep], points[keep]
    s = np.clip(s, 0.0, cum[-1])
    return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], axis=1)


def resample(points: np.ndarray, num: int) -> np.ndarray:
    """Resample an (N, 2) polyline to `num` points equally spaced by arc length: (num, 2)."""
    return interpolate(points, np.linspace(0.0, arc_length(points)[-1], num))


def num_pieces(points: np.ndarray, max_length: float) -> int:
    """Smallest number of equal pieces of length at most `max_length` covering the polyline (>= 1)."""
    return max(1, int(np.ceil(arc_length(points)[-1] / max_length - 1e-9)))


def cut_and_resample(points: np.ndarray, max_length: float, num: int, pieces: int | None = None) -> np.ndarray:
    """Cut an (N, 2) polyline into equal pieces of at most `max_length` and resample each.

    Args:
        points: (N, 2) polyline, N >= 1.
        max_length: maximum piece length (metres).
        num: points per piece (first and last point of a piece are its ends).
        pieces: force this number of pieces (e.g. to cut a lane boundary like its centerline).

    Returns:
        (K, num, 2) pieces in the polyline's direction; consecutive pieces share an end point.
    """
    k = num_pieces(points, max_length) if pieces is None else pieces
    total = arc_length(points)[-1]
    start = np.arange(k)[:, None] * (total / k)
    s = start + np.linspace(0.0, total / k, num)[None, :]
    return interpolate(points, s.reshape(-1)).reshape(k, num, 2)
