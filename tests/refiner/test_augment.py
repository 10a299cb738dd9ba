"""Training-input perturbation: identity when off, rigid rotation + speed scaling about the present position."""

from __future__ import annotations

import numpy as np

from model.refiner.data import perturb_modes


def _straight(speed: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(1, 31, dtype=np.float32) * 0.1
    modes = np.zeros((2, 3, 6, 30, 2), np.float32)
    modes[..., 0] = 5.0 + speed * t  # moving along +x from x = 5
    modes[..., 1] = -2.0
    pose = np.zeros((2, 3, 3), np.float32)
    pose[..., 0], pose[..., 1] = 5.0, -2.0
    return modes, pose


def test_probability_zero_is_identity():
    modes, pose = _straight()
    out = perturb_modes(modes, pose, 0.0, 0.1, 0.1, np.random.default_rng(0))
    np.testing.assert_allclose(out, modes, atol=1e-5)


def test_perturbation_is_rotation_and_scaling_about_the_present_position():
    modes, pose = _straight()
    out = perturb_modes(modes, pose, 1.0, 0.1, 0.1, np.random.default_rng(0))
    rel_in = modes - pose[:, :, None, None, :2]
    rel_out = out - pose[:, :, None, None, :2]
    ratio = np.linalg.norm(rel_out, axis=-1) / np.linalg.norm(rel_in, axis=-1)  # one speed factor per trajectory
    assert np.allclose(ratio, ratio[..., :1], atol=1e-4)
    assert not np.allclose(ratio, 1.0)
    heading = np.arctan2(rel_out[..., 1], rel_out[..., 0])  # a straight line stays straight, only rotated
    assert np.allclose(heading, heading[..., :1], atol=1e-4)
    assert np.abs(heading).max() < 0.6


def _real_batch_and_modes(real_scenes):
    from model.data.scene import collate
    from model.physics import predict_physics

    batch = collate(real_scenes)
    return batch, predict_physics(batch.hist_xy, batch.hist_mask, batch.pose)


def test_mirror_probability_zero_returns_the_inputs(real_scenes):
    from model.refiner.data import mirror_scenes

    batch, modes = _real_batch_and_modes(real_scenes)
    out, out_modes = mirror_scenes(batch, modes, 0.0, np.random.default_rng(0))
    assert out is batch and out_modes is modes


def test_mirror_keeps_every_metric_and_twice_is_identity(real_scenes):
    from model import metrics
    from model.refiner.data import mirror_scenes

    batch, modes = _real_batch_and_modes(real_scenes)
    once, once_modes = mirror_scenes(batch, modes, 1.0, np.random.default_rng(0))
    assert np.allclose(once.pose[..., 0], -batch.pose[..., 0]) and np.allclose(once.lanes[..., 1], batch.lanes[..., 1])
    assert not np.allclose(once.hist_xy, batch.hist_xy)
    scores = []
    for b, m in ((batch, modes), (once, once_modes)):
        acc = metrics.Accumulator()
        metrics.score_batch(acc, m, b)
        scores.append(acc.result())
    assert scores[0]["minJointMR"] > 0  # the miss rate (heading-dependent thresholds) is exercised
    for key in ("minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper"):
        assert np.isclose(scores[0][key], scores[1][key], atol=1e-6), key
    twice, twice_modes = mirror_scenes(once, once_modes, 1.0, np.random.default_rng(0))
    live = batch.agent_mask
    for name in ("hist_xy", "fut_xy", "lanes"):
        np.testing.assert_allclose(getattr(twice, name), getattr(batch, name), atol=1e-5)
    np.testing.assert_allclose(twice_modes, modes, atol=1e-5)
    dpsi = np.angle(np.exp(1j * (twice.pose[..., 2] - batch.pose[..., 2])))
    assert np.abs(dpsi[live]).max() < 1e-5


def test_mirrored_heading_points_along_the_mirrored_motion(real_scenes):
    from model.refiner.data import mirror_scenes

    batch, modes = _real_batch_and_modes(real_scenes)
    once, _ = mirror_scenes(batch, modes, 1.0, np.random.default_rng(0))
    for b in (batch, once):
        step = b.fut_xy[..., 9, :] - b.pose[..., :2]  # 1 s ahead
        moving = b.agent_mask & b.fut_mask[..., 9] & (np.linalg.norm(step, axis=-1) > 3.0)
        assert moving.sum() >= 3
        psi = b.pose[..., 2]
        cos = (step[..., 0] * np.cos(psi) + step[..., 1] * np.sin(psi)) / np.linalg.norm(step, axis=-1).clip(1e-6)
        assert np.median(cos[moving]) > 0.9  # the heading still points where the agent goes
