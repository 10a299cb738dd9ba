"""Argoverse 2 motion-forecasting reader: one scenario (parquet + map json) -> one `Scene`.

Scored agents are the focal and scored tracks; context agents are the tracks observed at the present step
(the hist_steps-th timestep). track_ids are the tracks' positions in the scenario's track list (AV2 ids
are strings); sizes are zero (AV2 has no object extents). Lanes are the lane segments' centerlines, cut
and resampled like INTERACTION lanelets; intersection from `is_intersection`, VEHICLE lanes -> road,
other lane types -> other.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from model.data.errors import DataError
from model.data.lanes import LaneFlags, LaneSet, build_lane_set, select_lanes
from model.data.scene import Scene
from model.io_spec import MAX_SCENE_LANES, SCENE_LANE_RADIUS

AV2_HIST_STEPS = 50  # Argoverse 2 motion forecasting: 5 s observed, 6 s predicted at 10 Hz
AV2_FUT_STEPS = 60


@dataclass(frozen=True)
class AV2Config:
    """Horizons and lane selection for Argoverse 2 scenes."""

    hist_steps: int = AV2_HIST_STEPS
    fut_steps: int = AV2_FUT_STEPS
    lane_radius: float = SCENE_LANE_RADIUS
    max_lanes: int = MAX_SCENE_LANES


def scenario_files(scenario_dir: Path) -> tuple[Path, Path]:
    """(scenario parquet, map json) of one AV2 scenario directory."""
    d = Path(scenario_dir)
    parquet, maps = sorted(d.glob("scenario_*.parquet")), sorted(d.glob("log_map_archive_*.json"))
    if not parquet or not maps:
        raise DataError(f"{d}: expected scenario_*.parquet and log_map_archive_*.json")
    return parquet[0], maps[0]


def load_av2_lanes(map_json: Path) -> LaneSet:
    """Lane pieces of every lane segment of an AV2 static map (city frame, metres)."""
    from av2.map.lane_segment import LaneType
    from av2.map.map_api import ArgoverseStaticMap

    avm = ArgoverseStaticMap.from_json(Path(map_json))
    segs = list(avm.vector_lane_segments.values())
    return build_lane_set(
        [s.id for s in segs],
        [avm.get_lane_segment_centerline(s.id)[:, :2] for s in segs],
        [s.left_lane_boundary.xyz[:, :2] for s in segs],
        [s.right_lane_boundary.xyz[:, :2] for s in segs],
        [
            LaneFlags(
                one_way=True,
                intersection=bool(s.is_intersection),
                subtype="road" if s.lane_type == LaneType.VEHICLE else "other",
            )
            for s in segs
        ],
    )


def _track_grids(tracks: list, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN001
    """(N, steps) valid, (N, steps, 2) xy, (N, steps) heading from AV2 tracks (city frame)."""
    valid = np.zeros((len(tracks), steps), dtype=bool)
    xy = np.zeros((len(tracks), steps, 2))
    psi = np.zeros((len(tracks), steps))
    for i, t in enumerate(tracks):
        ts = np.array([s.timestep for s in t.object_states], dtype=np.int64)
        ok = ts < steps
        valid[i, ts[ok]] = True
        xy[i, ts[ok]] = np.array([s.position for s in t.object_states], dtype=np.float64).reshape(-1, 2)[ok]
        psi[i, ts[ok]] = np.array([s.heading for s in t.object_states], dtype=np.float64)[ok]
    return valid, xy, psi


def read_av2_scene(scenario_dir: Path, cfg: AV2Config | None = None) -> Scene:
    """One AV2 scenario as a `Scene` (origin: the scored agents' mean present position)."""
    from av2.datasets.motion_forecasting.data_schema import TrackCategory
    from av2.datasets.motion_forecasting.scenario_serialization import load_argoverse_scenario_parquet

    cfg = cfg or AV2Config()
    parquet, map_json = scenario_files(scenario_dir)
    scenario = load_argoverse_scenario_parquet(parquet)
    h, n = cfg.hist_steps, cfg.hist_steps + cfg.fut_steps
    valid, xy, psi = _track_grids(scenario.tracks, n)
    wanted = (TrackCategory.FOCAL_TRACK, TrackCategory.SCORED_TRACK)
    scored_all = np.array([t.category in wanted for t in scenario.tracks])
    keep = np.flatnonzero(valid[:, h - 1])
    if not scored_all[keep].any():
        raise DataError(f"{parquet}: no focal/scored track observed at the present step {h - 1}")
    valid, xy, psi, scored = valid[keep], xy[keep], psi[keep], scored_all[keep]
    origin = xy[scored, h - 1].mean(axis=0)
    rel = np.where(valid[..., None], xy - origin, 0.0).astype(np.float32)
    psi32 = np.where(valid, psi, 0.0).astype(np.float32)
    lanes = load_av2_lanes(map_json)
    _, idx = select_lanes(lanes.points, xy[:, h - 1], np.array([0, len(keep)]), cfg.lane_radius, cfg.max_lanes)
    return Scene(
        recording=scenario.scenario_id,
        window=0,
        origin=origin,
        track_ids=keep.astype(np.int64),
        hist_xy=rel[:, :h],
        hist_mask=valid[:, :h],
        pose=np.concatenate([rel[:, h - 1], psi32[:, h - 1, None]], axis=1),
        size=np.zeros((len(keep), 2), np.float32),
        fut_xy=rel[:, h:],
        fut_mask=valid[:, h:],
        fut_psi=psi32[:, h:],
        scored=scored,
        lanes=(lanes.points[idx] - origin).astype(np.float32),
        lane_attr=lanes.attr[idx],
    )
