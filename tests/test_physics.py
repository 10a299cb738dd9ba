"""Physics reference forecaster: exact extrapolation of analytic histories, masks, CLI wiring."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from model import physics
from model.data.scene import Scene, collate
from model.io_spec import DT, FUT_STEPS, HIST_STEPS, LANE_ATTR_DIM, LANE_POINTS, NUM_MODES

CV, CTRV = 1, 0  # mode indices, see model.physics


def _batch(hist: np.ndarray, heading: float = 0.0, mask: np.ndarray | None = None):
    """One agent's (H, 2) history -> hist_xy (1, 1, H, 2), hist_mask, pose."""
    mask = np.ones(hist.shape[0], bool) if mask is None else mask
    pose = np.array([[[*hist[-1], heading]]])
    return hist[None, None], mask[None, None], pose


def _straight(speed: float, angle: float, steps: int, start: int) -> np.ndarray:
    n = np.arange(start, start + steps)[:, None]
    return np.array([3.0, -2.0]) + n * speed * DT * np.array([np.cos(angle), np.sin(angle)])


def _circle(radius: float, omega: float, steps: int, start: int) -> np.ndarray:
    phi = 0.4 + omega * DT * np.arange(start, start + steps)
    return np.array([10.0, 5.0]) + radius * np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def test_straight_constant_speed_is_exact_in_cv_and_ctrv() -> None:
    hist = _straight(8.0, 0.6, HIST_STEPS, -HIST_STEPS + 1)
    pred = physics.predict_physics(*_batch(hist, heading=0.6))
    assert pred.shape == (1, 1, NUM_MODES, FUT_STEPS, 2) and pred.dtype == np.float32
    truth = _straight(8.0, 0.6, FUT_STEPS, 1)
    np.testing.assert_allclose(pred[0, 0, CV], truth, atol=1e-4)
    np.testing.assert_allclose(pred[0, 0, CTRV], truth, atol=1e-4)
    np.testing.assert_allclose(pred[0, 0, 2], _straight(6.4, 0.6, FUT_STEPS, 1), atol=1e-4)
    np.testing.assert_allclose(pred[0, 0, 3], _straight(9.6, 0.6, FUT_STEPS, 1), atol=1e-4)


def test_circular_history_is_exact_in_ctrv() -> None:
    hist = _circle(20.0, 0.3, HIST_STEPS, -HIST_STEPS + 1)  # 6 m/s, turning left
    pred = physics.predict_physics(*_batch(hist))
    truth = _circle(20.0, 0.3, FUT_STEPS, 1)
    np.testing.assert_allclose(pred[0, 0, CTRV], truth, atol=1e-3)
    assert np.linalg.norm(pred[0, 0, CV, -1] - truth[-1]) > 5.0  # CV leaves the circle
    radii = np.linalg.norm(pred[0, 0, CTRV] - np.array([10.0, 5.0]), axis=-1)
    np.testing.assert_allclose(radii, 20.0, atol=1e-3)


def test_turn_bias_modes_turn_left_and_right() -> None:
    hist = _straight(10.0, 0.0, HIST_STEPS, -HIST_STEPS + 1)
    pred = physics.predict_physics(*_batch(hist))[0, 0, :, -1]
    base = pred[CTRV]
    assert pred[4, 1] > base[1] + 1.0 and pred[5, 1] < base[1] - 1.0
    assert pred[4, 1] == pytest.approx(-pred[5, 1] + 2 * base[1], abs=1e-3)


def test_stopped_and_single_step_agents_stay_put() -> None:
    still = np.tile([[4.0, 4.0]], (HIST_STEPS, 1))
    pred = physics.predict_physics(*_batch(still, heading=1.0))
    np.testing.assert_allclose(pred, 4.0, atol=1e-6)
    one = np.zeros((HIST_STEPS, 2))
    one[-1] = [7.0, -1.0]
    only_last = np.arange(HIST_STEPS) == HIST_STEPS - 1
    pred = physics.predict_physics(*_batch(one, heading=2.0, mask=only_last))
    np.testing.assert_allclose(pred[0, 0], np.broadcast_to([7.0, -1.0], pred.shape[2:]), atol=1e-6)


def test_batch_with_padded_agent_and_short_history() -> None:
    hist = np.zeros((2, 3, HIST_STEPS, 2))
    mask = np.zeros((2, 3, HIST_STEPS), bool)
    hist[0, 0] = _straight(5.0, 0.0, HIST_STEPS, -HIST_STEPS + 1)
    mask[0, 0] = True
    hist[1, 1, -3:] = _straight(5.0, np.pi / 2, 3, -2)  # only 3 observed steps
    mask[1, 1, -3:] = True
    pose = np.zeros((2, 3, 3))
    pose[..., :2] = hist[..., -1, :]
    pred = physics.predict_physics(hist, mask, pose)
    np.testing.assert_allclose(pred[0, 0, CV], _straight(5.0, 0.0, FUT_STEPS, 1), atol=1e-4)
    np.testing.assert_allclose(pred[1, 1, CV], _straight(5.0, np.pi / 2, FUT_STEPS, 1), atol=1e-4)
    np.testing.assert_allclose(pred[0, 1:], 0.0)  # padded agents
    np.testing.assert_allclose(pred[1, 0], 0.0)


def test_config_validates_mode_count() -> None:
    with pytest.raises(ValueError, match="entries"):
        physics.PhysicsConfig(speed_scale=(1.0,))


def _scene(window: int) -> Scene:
    """Two cars on parallel straight lines, GT continuing at constant speed, one straight lane each."""
    hist = np.stack([_straight(6.0, 0.0, HIST_STEPS, -HIST_STEPS + 1) + [0, dy] for dy in (0.0, 4.0)])
    fut = np.stack([_straight(6.0, 0.0, FUT_STEPS, 1) + [0, dy] for dy in (0.0, 4.0)])
    lane_x = np.linspace(-10.0, 40.0, LANE_POINTS)
    lanes = np.stack([np.stack([lane_x, np.full_like(lane_x, y)], -1) for y in (-2.0, 2.0)])
    attr = np.zeros((2, LANE_ATTR_DIM))
    attr[:, 0] = 3.5
    return Scene(
        recording="synthetic/straight",
        window=window,
        origin=np.zeros(2),
        track_ids=np.array([1, 2]),
        hist_xy=hist.astype(np.float32),
        hist_mask=np.ones((2, HIST_STEPS), bool),
        pose=np.concatenate([hist[:, -1], np.zeros((2, 1))], axis=1).astype(np.float32),
        size=np.tile([4.5, 1.8], (2, 1)).astype(np.float32),
        fut_xy=fut.astype(np.float32),
        fut_mask=np.ones((2, FUT_STEPS), bool),
        fut_psi=np.zeros((2, FUT_STEPS), np.float32),
        scored=np.ones(2, bool),
        lanes=lanes.astype(np.float32),
        lane_attr=attr.astype(np.float32),
    )


def test_evaluate_physics_on_collated_scenes() -> None:
    batches = [collate([_scene(0), _scene(1)]), collate([_scene(2)])]
    r = physics.evaluate_physics(batches)
    assert r["scenes"] == 3 and r["scored_agents"] == 6
    assert r["minJointFDE"] < 1e-3 and r["minJointADE"] < 1e-3 and r["minJointMR"] == 0.0
    assert r["actorMR"] == 0.0 and r["collision_rate"] == 0.0 and r["collision_rate_gt"] == 0.0
    assert 0.0 < r["offlane_rate"] < 2 / NUM_MODES  # only the two turn-bias worlds leave the lanes
    assert physics.evaluate_physics(batches, max_batches=1)["scenes"] == 2


def test_register_adds_physics_subcommand() -> None:
    parser = argparse.ArgumentParser()
    physics.register(parser.add_subparsers())
    args = parser.parse_args(["physics", "--data-root", "/x", "--cache-dir", "c"])
    assert args.func is physics.run_cli and args.split == "val" and str(args.cache_dir) == "c"
