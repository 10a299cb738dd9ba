"""HistoryEncoder: frame invariance, masked steps never read, one implementation for both networks."""

from __future__ import annotations

import torch

from model.baseline import network as baseline_network
from model.nn.geometry import rotate, rotation
from model.nn.history import HistoryEncoder


def _inputs(real_inputs):
    return real_inputs["hist_xy"], real_inputs["hist_mask"], real_inputs["pose"]


def test_rotating_and_translating_the_scene_leaves_the_feature_unchanged(real_inputs):
    torch.manual_seed(0)
    enc = HistoryEncoder(32).eval()
    xy, mask, pose = _inputs(real_inputs)
    r, shift = rotation(torch.tensor(-2.3)), torch.tensor([-140.0, 65.0])
    moved_xy = rotate(xy, r) + shift
    moved_pose = torch.cat([rotate(pose[..., :2], r) + shift, pose[..., 2:] - 2.3], -1)
    with torch.no_grad():
        ref, got = enc(xy, mask, pose), enc(moved_xy, mask, moved_pose)
    m = real_inputs["agent_mask"]
    torch.testing.assert_close(got[m], ref[m], atol=2e-4, rtol=0)


def test_values_of_masked_steps_are_never_read(real_inputs):
    torch.manual_seed(0)
    enc = HistoryEncoder(32).eval()
    xy, mask, pose = _inputs(real_inputs)
    mask = mask.clone()
    mask[:, :, :4] = False  # a shorter history
    garbage = torch.where(mask[..., None], xy, torch.full_like(xy, -7e3))
    with torch.no_grad():
        torch.testing.assert_close(enc(garbage, mask, pose), enc(xy, mask, pose), atol=0, rtol=0)
        assert (enc(xy, mask, pose) - enc(xy, real_inputs["hist_mask"], pose)).abs().amax() > 1e-4


def test_the_baseline_uses_the_shared_encoder():
    assert baseline_network.HistoryEncoder is HistoryEncoder
