"""Hand-computed cases for model.safety."""

from __future__ import annotations

import numpy as np
import pytest

from model import safety
from model.io_spec import LANE_ATTR_DIM, LANE_ATTRS

CAR = (4.0, 2.0)  # length, width


def _worlds(*trajs: np.ndarray) -> np.ndarray:
    """Agents' (T, 2) trajectories -> (1, A, 1, T, 2)."""
    return np.stack(trajs)[None, :, None]


def _sizes(n: int) -> np.ndarray:
    return np.tile(np.asarray(CAR), (1, n, 1))


def _steps(t: int, start, step) -> np.ndarray:
    return np.asarray(start, float) + np.arange(t)[:, None] * np.asarray(step, float)


def test_crossing_boxes_collide() -> None:
    a = _steps(21, (-10.0, 0.0), (1.0, 0.0))
    b = _steps(21, (0.0, -10.0), (0.0, 1.0))  # both at the origin at step 10
    assert safety.collision_rate(_worlds(a, b), _sizes(2), np.ones((1, 2), bool)) == 1.0
    assert safety.collision_rate(_worlds(a[:5], b[:5]), _sizes(2), np.ones((1, 2), bool)) == 0.0


def test_parallel_far_apart_do_not_collide() -> None:
    a = _steps(30, (0.0, 0.0), (1.0, 0.0))
    b = _steps(30, (0.0, 10.0), (1.0, 0.0))
    assert safety.collision_counts(_worlds(a, b), _sizes(2), np.ones((1, 2), bool)) == (0, 1)


def test_touching_at_known_step() -> None:
    lead = _steps(12, (0.0, 0.0), (1.0, 0.0))
    chaser = _steps(12, (-10.0, 0.0), (2.0, 0.0))  # centre gap 10 - t: bumpers touch (gap 4) at t = 6
    mask = np.ones((1, 2), bool)
    for t, expected in [(6, 0.0), (7, 1.0), (12, 1.0)]:
        assert safety.collision_rate(_worlds(lead[:t], chaser[:t]), _sizes(2), mask) == expected, t
    corners = safety.box_corners(np.stack([lead, chaser]), np.zeros((2, 12)), np.tile(CAR, (2, 12, 1)))
    overlap = safety.boxes_overlap(corners[0], corners[1])
    assert overlap.argmax() == 6 and overlap.sum() == 6


def test_oriented_boxes_use_motion_heading() -> None:
    u = np.array([1.0, 1.0]) / np.sqrt(2)  # both drive north-east, 2.5 m apart sideways
    a = _steps(10, (0.0, 0.0), u)
    b = a + 2.5 * np.array([-u[1], u[0]])  # axis-aligned 4 x 2 boxes here would overlap
    mask = np.ones((1, 2), bool)
    assert safety.collision_rate(_worlds(a, b), _sizes(2), mask) == 0.0
    np.testing.assert_allclose(safety.displacement_heading(a), np.pi / 4)


def test_heading_keeps_previous_on_small_steps() -> None:
    traj = np.array([[0.0, 0.0], [0.05, 0.0], [0.05, 1.0], [0.06, 1.0], [0.06, 1.05]])
    expected = [0.7, 0.7, np.pi / 2, np.pi / 2, np.pi / 2]
    np.testing.assert_allclose(safety.displacement_heading(traj, np.array(0.7)), expected)
    np.testing.assert_allclose(safety.displacement_heading(traj), [np.pi / 2] * 5)
    np.testing.assert_allclose(safety.displacement_heading(np.zeros((3, 2))), 0.0)


def test_rate_counts_worlds_and_pairs_and_masks() -> None:
    t = 21
    a = _steps(t, (-10.0, 0.0), (1.0, 0.0))
    b = _steps(t, (0.0, -10.0), (0.0, 1.0))
    far = _steps(t, (50.0, 50.0), (1.0, 0.0))
    pred = np.stack([np.stack([a, b, far]), np.stack([a, far + 20.0, far])], axis=1)[None]  # (1, 3, 2, T, 2)
    pred = np.concatenate([pred, np.repeat(pred[:, :1], 1, axis=1)], axis=1)  # 4th agent = copy of a
    mask = np.array([[True, True, True, False]])
    # world 0: pair (a, b) collides; world 1: nothing. 3 valid pairs x 2 worlds.
    assert safety.collision_counts(pred, _sizes(4), mask) == (1, 6)
    assert safety.collision_rate(pred, _sizes(4), mask) == pytest.approx(1 / 6)
    mask[0, 3] = True  # the copy overlaps a in both worlds and b in world 0
    assert safety.collision_counts(pred, _sizes(4), mask) == (4, 12)


def test_chunking_does_not_change_counts(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(1)
    pred = np.cumsum(rng.normal(scale=1.5, size=(3, 9, 2, 15, 2)), axis=3)
    size = rng.uniform(1.0, 5.0, (3, 9, 2))
    mask = rng.random((3, 9)) < 0.8
    heading0 = rng.uniform(-3, 3, (3, 9))
    full = safety.collision_counts(pred, size, mask, heading0)
    monkeypatch.setattr(safety, "CHUNK_ELEMENTS", 1)
    assert safety.collision_counts(pred, size, mask, heading0) == full
    pairs = sum(int(n) * (int(n) - 1) // 2 for n in mask.sum(axis=1))
    assert full[0] > 0 and full[1] == pairs * 2


def test_gt_as_single_world() -> None:
    a = _steps(21, (-10.0, 0.0), (1.0, 0.0))
    b = _steps(21, (0.0, -10.0), (0.0, 1.0))
    gt = np.stack([a, b])[None]  # (1, A, T, 2)
    assert safety.collision_rate(gt[:, :, None], _sizes(2), np.ones((1, 2), bool), np.zeros((1, 2))) == 1.0


def _lane_scene(points: np.ndarray, width: float = 3.5):
    """One straight lane along x from 0 to 18 m; points (N, 2) as one agent's one world."""
    lanes = np.stack([_steps(10, (0.0, 0.0), (2.0, 0.0)), _steps(10, (0.0, 5.0), (2.0, 0.0))])[None]
    attr = np.zeros((1, 2, LANE_ATTR_DIM))
    attr[..., LANE_ATTRS.index("width")] = width
    lane_mask = np.array([[True, False]])  # the second lane (at y = 5) is padding
    return points[None, None, None], lanes, attr, lane_mask, np.ones((1, 1), bool)


@pytest.mark.parametrize(
    ("point", "off"),
    [((5.0, 0.0), 0), ((5.0, 1.7), 0), ((5.0, 3.0), 1), ((5.0, 5.0), 1), ((19.5, 0.0), 0), ((21.0, 0.0), 1)],
    ids=["on-centerline", "inside-half-width", "3m-off", "on-padded-lane", "past-end-inside", "past-end-3m"],
)
def test_offlane_single_point(point, off) -> None:
    args = _lane_scene(np.array([point]))
    assert safety.offlane_counts(*args) == (off, 1)


def test_offlane_rate_masks_and_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    pts = np.array([[1.0, 0.5], [3.0, 3.0], [9.0, -1.0], [30.0, 0.0]])
    pred, lanes, attr, lane_mask, _ = _lane_scene(pts)
    pred = np.concatenate([pred, pred + 100.0], axis=1)  # a second, padded agent far away
    agent_mask = np.array([[True, False]])
    assert safety.offlane_rate(pred, lanes, attr, lane_mask, agent_mask) == pytest.approx(0.5)
    monkeypatch.setattr(safety, "CHUNK_ELEMENTS", 1)
    assert safety.offlane_counts(pred, lanes, attr, lane_mask, agent_mask) == (2, 4)
    assert safety.offlane_counts(pred, lanes, attr, lane_mask, np.ones((1, 2), bool)) == (6, 8)


def _offlane_reference(pred, lanes, attr, lane_mask, agent_mask) -> int:
    """Per-point loop with the textbook point-to-segment distance."""
    off = 0
    for b, a, k, t in np.ndindex(pred.shape[:4]):
        if not agent_mask[b, a]:
            continue
        p, on = pred[b, a, k, t], False
        for lane in np.nonzero(lane_mask[b])[0]:
            for s0, s1 in zip(lanes[b, lane, :-1], lanes[b, lane, 1:], strict=True):
                u = np.clip(np.dot(p - s0, s1 - s0) / max(np.dot(s1 - s0, s1 - s0), 1e-12), 0, 1)
                on |= np.linalg.norm(p - (s0 + u * (s1 - s0))) <= attr[b, lane, LANE_ATTRS.index("width")] / 2
        off += not on
    return off


def test_offlane_matches_reference_loop() -> None:
    rng = np.random.default_rng(2)
    pred = rng.uniform(-20, 20, (2, 3, 2, 4, 2))
    lanes = np.cumsum(rng.normal(scale=3.0, size=(2, 5, 4, 2)), axis=2) + rng.uniform(-15, 15, (2, 5, 1, 2))
    lanes[0, 1, 2] = lanes[0, 1, 1]  # a zero-length segment
    attr = rng.uniform(2.0, 6.0, (2, 5, LANE_ATTR_DIM))
    lane_mask = rng.random((2, 5)) < 0.8
    agent_mask = np.array([[True, True, False], [True, False, False]])
    expected = _offlane_reference(pred, lanes, attr, lane_mask, agent_mask)
    assert 0 < expected < 24
    assert safety.offlane_counts(pred, lanes, attr, lane_mask, agent_mask) == (expected, 24)
