"""Scenes built from one small real recording satisfy the scene spec."""

from pathlib import Path

import numpy as np
import pytest
from helpers import SMALL_RECORDING

from model.data import interaction as ia
from model.data.lanes import LaneSet
from model.io_spec import (
    FUT_STEPS,
    HIST_STEPS,
    LANE_ATTR_DIM,
    LANE_MAX_LENGTH,
    LANE_POINTS,
    MIN_SCORED_AGENTS,
    SCENE_LANE_RADIUS,
    WINDOW_STRIDE,
)

N = HIST_STEPS + FUT_STEPS


@pytest.fixture(scope="module")
def raw(data_root: Path):
    return ia.read_tracks(ia.track_path(data_root, SMALL_RECORDING))


@pytest.fixture(scope="module")
def lanes(data_root: Path) -> LaneSet:
    return ia.load_lane_set(ia.map_path(data_root, SMALL_RECORDING.split("/")[0]))


@pytest.fixture(scope="module")
def built(raw, lanes: LaneSet) -> dict[str, np.ndarray]:
    return ia.build_windows(raw, lanes)


def _reference_windows(raw) -> list[tuple[int, int]]:
    """(window index, scored count) of kept windows, by a plain per-window loop (independent of the grid)."""
    f0, f1 = int(raw.frame_id.min()), int(raw.frame_id.max())
    frames = raw.groupby("track_id").frame_id.agg(["min", "max"])
    out = []
    for k, start in enumerate(range(f0, f1 - N + 2, WINDOW_STRIDE)):
        n = int(((frames["min"] <= start) & (frames["max"] >= start + N - 1)).sum())  # tracks are gap-free
        if n >= MIN_SCORED_AGENTS:
            out.append((k, n))
    return out


def test_window_count_formula(raw, built) -> None:
    ref = _reference_windows(raw)
    assert len(ref) >= 20  # the fixture's 30 s hold 27 windows
    np.testing.assert_array_equal(built["window"], [k for k, _ in ref])
    scored = np.add.reduceat(built["scored"].astype(int), built["agent_offsets"][:-1])
    np.testing.assert_array_equal(scored, [n for _, n in ref])
    span = int(raw.frame_id.max() - raw.frame_id.min() + 1)
    assert built["window"].max() <= (span - N) // WINDOW_STRIDE


def test_masks(built) -> None:
    assert built["hist_xy"].shape[1:] == (HIST_STEPS, 2) and built["fut_xy"].shape[1:] == (FUT_STEPS, 2)
    assert built["hist_mask"][:, -1].all()
    s = built["scored"]
    assert built["hist_mask"][s].all() and built["fut_mask"][s].all()
    assert not (built["hist_mask"][~s].all(1) & built["fut_mask"][~s].all(1)).any()
    assert (built["hist_xy"][~built["hist_mask"]] == 0).all()
    assert (built["fut_xy"][~built["fut_mask"]] == 0).all()


def test_origin_and_values_match_raw_csv(raw, built) -> None:
    off, s = built["agent_offsets"], built["scored"]
    for j in (0, len(built["window"]) // 2, len(built["window"]) - 1):
        ag = slice(off[j], off[j + 1])
        np.testing.assert_allclose(built["pose"][ag][s[ag], :2].astype(np.float64).mean(0), 0.0, atol=1e-3)
        present = int(raw.frame_id.min()) + int(built["window"][j]) * WINDOW_STRIDE + HIST_STEPS - 1
        a = off[j]  # first agent of the scene
        row = raw[(raw.track_id == built["track_ids"][a]) & (raw.frame_id == present)].iloc[0]
        np.testing.assert_allclose(built["pose"][a, :2] + built["origin"][j], [row.x, row.y], atol=1e-3)
        assert built["pose"][a, 2] == pytest.approx(row.psi_rad, abs=1e-6)
        nxt = raw[(raw.track_id == row.track_id) & (raw.frame_id == present + 1)]
        if len(nxt):
            np.testing.assert_allclose(built["fut_xy"][a, 0] + built["origin"][j], nxt[["x", "y"]].iloc[0], atol=1e-3)
            assert built["fut_psi"][a, 0] == pytest.approx(nxt.psi_rad.iloc[0], abs=1e-6)
        context = raw[raw.frame_id == present].track_id.sort_values().to_numpy()
        np.testing.assert_array_equal(built["track_ids"][ag], context)


def test_lane_set_shapes_and_attributes(lanes: LaneSet) -> None:
    assert lanes.points.shape[1:] == (LANE_POINTS, 2) and lanes.attr.shape[1] == LANE_ATTR_DIM
    seg = np.linalg.norm(np.diff(lanes.points, axis=1), axis=-1).sum(1)
    assert (seg <= LANE_MAX_LENGTH + 1e-3).all()
    assert (lanes.attr[:, 3:].sum(1) == 1).all()  # subtype one-hot
    assert 2.0 < np.median(lanes.attr[:, 0]) < 6.0  # lane width, metres
    assert 0 < lanes.attr[:, 2].sum() < len(lanes.attr)  # some, not all, in intersections


def test_lanes_within_radius_nearest_first(built, lanes: LaneSet) -> None:
    off, loff = built["agent_offsets"], built["lane_offsets"]
    for j in (0, len(built["window"]) - 1):
        pos = built["pose"][off[j] : off[j + 1], :2].astype(np.float64) + built["origin"][j]
        idx = built["lane_idx"][loff[j] : loff[j + 1]]
        d = np.linalg.norm(lanes.points[:, :, None] - pos[None, None], axis=-1).min((1, 2))
        assert (d[idx] <= SCENE_LANE_RADIUS).all() and (np.diff(d[idx]) >= -1e-4).all()
        assert set(idx) == set(np.flatnonzero(d <= SCENE_LANE_RADIUS))


def test_scored_agents_lie_on_lanes(built, lanes: LaneSet) -> None:
    s = built["scored"]
    wi = np.repeat(np.arange(len(built["window"])), np.diff(built["agent_offsets"]))
    pos = built["pose"][s, :2].astype(np.float64) + built["origin"][wi[s]]
    d = np.linalg.norm(pos[:, None] - lanes.points.reshape(-1, 2)[None], axis=-1).min(1)
    assert np.median(d) < 3.0


@pytest.mark.integration
def test_full_data_counts(shared_data_root: Path) -> None:
    """The spec's independently counted totals over every recording (lanes skipped to stay fast)."""
    data_root = shared_data_root
    no_lanes = LaneSet(
        np.zeros((0, LANE_POINTS, 2), np.float32), np.zeros((0, LANE_ATTR_DIM), np.float32), np.zeros(0, np.int64)
    )
    scenes = scored = 0
    for rec in ia.find_recordings(data_root):
        w = ia.build_windows(ia.read_tracks(ia.track_path(data_root, rec)), no_lanes)
        scenes += len(w["window"])
        scored += int(w["scored"].sum())
    assert (scenes, scored) == (34_614, 278_398)
