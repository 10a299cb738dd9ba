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
