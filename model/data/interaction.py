"""INTERACTION reader: lanelet2 maps -> LaneSet, track files -> windows of scenes (ragged numpy arrays).

Layout: DIR/maps/<LOCATION>.osm and DIR/recorded_trackfiles/<LOCATION>/vehicle_tracks_NNN.csv[.gz].
A recording is named "LOCATION/vehicle_tracks_NNN". Windows of HIST_STEPS + FUT_STEPS frames start at the
recording's first frame and then every WINDOW_STRIDE frames; the present is the window's HIST_STEPS-th frame.
Intersection lanes: a bound of type `virtual` (lanelet2's RoutingGraph segfaults on several INTERACTION maps
in this lanelet2 version, so `conflicting()` is not used).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from model.data.errors import DataError
from model.data.lanes import LaneFlags, LaneSet, build_lane_set, select_lanes
from model.data.polyline import resample
from model.io_spec import (
    FUT_STEPS,
    HIST_STEPS,
    MAX_SCENE_LANES,
    MIN_SCORED_AGENTS,
    SCENE_LANE_RADIUS,
    WINDOW_STRIDE,
)

COLUMNS: tuple[str, ...] = (
    "track_id",
    "frame_id",
    "timestamp_ms",
    "agent_type",
    "x",
    "y",
    "vx",
    "vy",
    "psi_rad",
    "length",
    "width",
)
_REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class WindowConfig:
    """How a recording is cut into scenes (defaults from `model.io_spec`)."""

    hist_steps: int = HIST_STEPS
    fut_steps: int = FUT_STEPS
    stride: int = WINDOW_STRIDE
    min_scored: int = MIN_SCORED_AGENTS
    lane_radius: float = SCENE_LANE_RADIUS
    max_lanes: int = MAX_SCENE_LANES


def default_data_root() -> Path:
    """`$SREFINER_DATA_ROOT`, else `../shared/data/interaction` relative to the repository root."""
    env = os.environ.get("SREFINER_DATA_ROOT")
    return Path(env) if env else (_REPO_ROOT.parent / "shared" / "data" / "interaction").resolve()


# --- recordings ---------------------------------------------------------------------------------------


def track_path(data_root: Path, recording: str) -> Path:
    """Path of a recording's track file (.csv or .csv.gz)."""
    base = Path(data_root) / "recorded_trackfiles" / recording
    for suffix in (".csv", ".csv.gz"):
        if base.with_name(base.name + suffix).is_file():
            return base.with_name(base.name + suffix)
    raise DataError(f"{base}.csv[.gz]: track file not found")


def map_path(data_root: Path, location: str) -> Path:
    return Path(data_root) / "maps" / f"{location}.osm"


def find_recordings(data_root: Path) -> list[str]:
    """All recordings under `data_root`, sorted; each must have its map."""
    root = Path(data_root) / "recorded_trackfiles"
    files = sorted(root.glob("*/vehicle_tracks_*.csv")) + sorted(root.glob("*/vehicle_tracks_*.csv.gz"))
    names = sorted({f"{f.parent.name}/{f.name.split('.')[0]}" for f in files})
    if not names:
        raise DataError(f"{root}: no recordings (expected <LOCATION>/vehicle_tracks_*.csv[.gz])")
    for loc in sorted({n.split("/")[0] for n in names}):
        if not map_path(data_root, loc).is_file():
            raise DataError(f"{map_path(data_root, loc)}: map missing for recordings of {loc}")
    return names


def read_tracks(path: Path) -> pd.DataFrame:
    """Read and validate a track file: all columns, no NaN coordinates, increasing frames per track."""
    try:
        df = pd.read_csv(path)
    except (OSError, ValueError) as e:
        raise DataError(f"{path}: cannot read track file: {e}") from e
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise DataError(f"{path}: missing column(s) {missing}")
    nan = df[["x", "y", "psi_rad"]].isna().any(axis=1).to_numpy()
    if nan.any():
        row = df.iloc[int(np.argmax(nan))]
        raise DataError(f"{path}: NaN coordinate for track {row.track_id} at frame {row.frame_id}")
    if df.empty:
        raise DataError(f"{path}: no rows")
    same = df.track_id.to_numpy()[1:] == df.track_id.to_numpy()[:-1]
    bad = same & (np.diff(df.frame_id.to_numpy()) <= 0)
    if bad.any():
        row = df.iloc[int(np.argmax(bad)) + 1]
        raise DataError(f"{path}: non-monotonic or duplicate frame {row.frame_id} in track {row.track_id}")
    if df.duplicated(["track_id", "frame_id"]).any():
        raise DataError(f"{path}: duplicate (track_id, frame_id) rows")
    return df


# --- maps ---------------------------------------------------------------------------------------------


def _xy(linestring) -> np.ndarray:  # noqa: ANN001 (lanelet2 type)
    return np.array([(p.x, p.y) for p in linestring], dtype=np.float64).reshape(-1, 2)


def _chain(parts: list[np.ndarray]) -> np.ndarray:
    """Join polylines into one by repeatedly attaching the part whose end is closest to the chain's ends."""
    chain, rest = parts[0], list(parts[1:])
    while rest:
        gaps = [
            [
                np.linalg.norm(chain[-1] - p[0]),
                np.linalg.norm(chain[-1] - p[-1]),
                np.linalg.norm(chain[0] - p[-1]),
                np.linalg.norm(chain[0] - p[0]),
            ]
            for p in rest
        ]
        i, how = np.unravel_index(int(np.argmin(gaps)), (len(rest), 4))
        p = rest.pop(int(i))
        chain = [
            np.concatenate([chain, p]),
            np.concatenate([chain, p[::-1]]),
            np.concatenate([p, chain]),
            np.concatenate([p[::-1], chain]),
        ][how]
    return chain


def _orient(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orient two bound polylines alike, with `left` on the left of travel; returns center, left, right."""
    if np.linalg.norm(left[0] - right[-1]) + np.linalg.norm(left[-1] - right[0]) < np.linalg.norm(
        left[0] - right[0]
    ) + np.linalg.norm(left[-1] - right[-1]):
        right = right[::-1]
    n = max(len(left), len(right), 2) * 2
    center = (resample(left, n) + resample(right, n)) / 2
    d, off = center[-1] - center[0], left.mean(0) - right.mean(0)
    if d[0] * off[1] - d[1] * off[0] < 0:
        left, right, center = left[::-1], right[::-1], center[::-1]
    return center, left, right


def _osm_bounds(path: Path) -> dict[int, dict[str, list[int]]]:
    """lanelet id -> {"left": [way ids], "right": [way ids]} from the raw OSM relations."""
    out: dict[int, dict[str, list[int]]] = {}
    for rel in ET.parse(path).getroot().iter("relation"):
        roles: dict[str, list[int]] = {"left": [], "right": []}
        for m in rel.iter("member"):
            if m.get("type") == "way" and m.get("role") in roles:
                roles[m.get("role")].append(int(m.get("ref")))
        out[int(rel.get("id"))] = roles
    return out


def _is_virtual(linestrings) -> bool:  # noqa: ANN001
    return any("type" in ls.attributes and ls.attributes["type"] == "virtual" for ls in linestrings)


def load_lane_set(path: Path) -> LaneSet:
    """Load a lanelet2 map and cut every lanelet centerline into lane pieces (map frame, metres).

    Lanelets whose bounds lanelet2 drops (bounds made of several OSM ways: the ~10 'not exactly one
    border' errors of loadRobust) are rebuilt by chaining their member ways.
    """
    import lanelet2
    from lanelet2.projection import UtmProjector

    if not Path(path).is_file():
        raise DataError(f"{path}: map file not found")
    try:
        lmap, _errors = lanelet2.io.loadRobust(str(path), UtmProjector(lanelet2.io.Origin(0, 0)))
    except Exception as e:  # lanelet2 raises its own (non-Python) exception types
        raise DataError(f"{path}: map does not load: {e}") from e
    lanelets = list(lmap.laneletLayer)
    if not lanelets:
        raise DataError(f"{path}: map does not load (no lanelets)")
    relations: dict[int, dict[str, list[int]]] | None = None
    ids, centers, lefts, rights, flags = [], [], [], [], []
    for ll in lanelets:
        left, right, bounds = _xy(ll.leftBound), _xy(ll.rightBound), [ll.leftBound, ll.rightBound]
        if len(left) >= 2 and len(right) >= 2:
            center = _xy(ll.centerline)
        else:
            relations = _osm_bounds(Path(path)) if relations is None else relations
            roles = relations.get(ll.id, {"left": [], "right": []})
            ways = {
                r: [lmap.lineStringLayer[w] for w in roles[r] if lmap.lineStringLayer.exists(w)]
                for r in ("left", "right")
            }
            if not ways["left"] or not ways["right"]:
                continue
            bounds = ways["left"] + ways["right"]
            center, left, right = _orient(
                _chain([_xy(w) for w in ways["left"]]), _chain([_xy(w) for w in ways["right"]])
            )
        attrs = ll.attributes
        sub = attrs["subtype"] if "subtype" in attrs else "other"
        ids.append(ll.id)
        centers.append(center)
        lefts.append(left)
        rights.append(right)
        flags.append(
            LaneFlags(
                one_way=(attrs["one_way"] if "one_way" in attrs else "yes") != "no",
                intersection=_is_virtual(bounds),
                subtype=sub if sub in ("road", "highway") else "other",
            )
        )
    return build_lane_set(ids, centers, lefts, rights, flags)


# --- windows ------------------------------------------------------------------------------------------


def _grid(df: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Pivot a track file into dense (tracks, frames) grids; returns track ids, valid mask, value grids."""
    track_ids, ti = np.unique(df.track_id.to_numpy(), return_inverse=True)
    fi = df.frame_id.to_numpy() - df.frame_id.min()
    shape = (len(track_ids), int(fi.max()) + 1)
    valid = np.zeros(shape, dtype=bool)
    valid[ti, fi] = True
    grids = {}
    for col in ("x", "y", "psi_rad", "length", "width"):
        g = np.zeros(shape, dtype=np.float64)
        g[ti, fi] = df[col].to_numpy(dtype=np.float64)
        grids[col] = g
    return track_ids.astype(np.int64), valid, grids


def window_starts(num_frames: int, window: int, stride: int) -> np.ndarray:
    """Start offsets (from the first frame) of every window of `window` frames that fits."""
    return np.arange(0, max(num_frames - window + 1, 0), stride)


def build_windows(df: pd.DataFrame, lanes: LaneSet, cfg: WindowConfig | None = None) -> dict[str, np.ndarray]:
    """All kept windows of one recording as ragged arrays (scenes concatenated, with offsets).

    Returns (W kept windows, M agents over all of them, scene frame = map minus `origin`):
        window (W,) int32 index of the window in the recording (start frame = first + index * stride);
        origin (W, 2) float64; agent_offsets (W + 1,) int64; track_ids (M,) int64;
        hist_xy (M, H, 2) f32; hist_mask (M, H) bool; pose (M, 3) f32; size (M, 2) f32;
        fut_xy (M, T, 2) f32; fut_mask (M, T) bool; fut_psi (M, T) f32; scored (M,) bool;
        lane_offsets (W + 1,) int64; lane_idx (sum L,) int32 indices into `lanes`.
    """
    cfg = cfg or WindowConfig()
    h, n = cfg.hist_steps, cfg.hist_steps + cfg.fut_steps
    track_ids, valid, g = _grid(df)
    starts = window_starts(valid.shape[1], n, cfg.stride)
    csum = np.concatenate([np.zeros((len(track_ids), 1), np.int64), np.cumsum(valid, axis=1)], axis=1)
    full = (csum[:, starts + n] - csum[:, starts]) == n  # (tracks, windows) scored
    present = valid[:, starts + h - 1]  # (tracks, windows) context
    keep = np.flatnonzero(full.sum(axis=0) >= cfg.min_scored)
    wi, ti = np.nonzero(present[:, keep].T)  # agents sorted by window, then track
    frames = starts[keep][wi][:, None] + np.arange(n)[None, :]  # (M, n)
    mask = valid[ti[:, None], frames]
    scored = full[ti, keep[wi]]
    pos = np.stack([g["x"][ti[:, None], frames], g["y"][ti[:, None], frames]], axis=-1)  # (M, n, 2) map
    cnt = np.bincount(wi, weights=scored, minlength=len(keep))
    origin = np.stack([np.bincount(wi, scored * pos[:, h - 1, k], len(keep)) / cnt for k in (0, 1)], axis=1)
    rel = np.where(mask[..., None], pos - origin[wi][:, None, :], 0.0).astype(np.float32)
    psi = np.where(mask, g["psi_rad"][ti[:, None], frames], 0.0).astype(np.float32)
    pf = starts[keep][wi] + h - 1
    agent_offsets = np.concatenate([[0], np.cumsum(np.bincount(wi, minlength=len(keep)))]).astype(np.int64)
    lane_offsets, lane_idx = select_lanes(lanes.points, pos[:, h - 1], agent_offsets, cfg.lane_radius, cfg.max_lanes)
    return {
        "window": (starts[keep] // cfg.stride).astype(np.int32),
        "origin": origin,
        "agent_offsets": agent_offsets,
        "track_ids": track_ids[ti],
        "hist_xy": rel[:, :h],
        "hist_mask": mask[:, :h],
        "pose": np.concatenate([rel[:, h - 1], psi[:, h - 1, None]], axis=1),
        "size": np.stack([g["length"][ti, pf], g["width"][ti, pf]], axis=1).astype(np.float32),
        "fut_xy": rel[:, h:],
        "fut_mask": mask[:, h:],
        "fut_psi": psi[:, h:],
        "scored": scored,
        "lane_offsets": lane_offsets,
        "lane_idx": lane_idx,
    }
