"""Joint WTA Huber loss and the baseline-prediction file format."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from model import io_spec
from model.refiner.data import Predictions, load_predictions, save_predictions
from model.refiner.loss import joint_best_world, laplace_nll, refinement_loss


def _scene():
    gt = torch.zeros(1, 3, 4, 2)
    gt[..., 0] = torch.arange(4.0)
    fut_mask = torch.ones(1, 3, 4, dtype=torch.bool)
    agent_mask = torch.tensor([[True, True, False]])
    scored = torch.tensor([[True, True, False]])
    return gt, fut_mask, agent_mask, scored


def test_best_world_is_joint_over_scored_agents():
    gt, fut_mask, _, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, 0, 0] += 1.0  # world 0: agent 0 off by 1 m, agent 1 exact -> mean 0.5
    pred[0, 1, 1] += 0.8  # world 1: agent 1 off by 0.8 m               -> mean 0.4
    pred[0, 2, 1] += 100.0  # an unscored padded agent must not matter
    assert joint_best_world(pred, gt, fut_mask, scored).tolist() == [1]


def test_loss_is_huber_of_each_iterations_best_world_averaged():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    it1 = pred.clone()
    it1[0, :2, 0] += torch.tensor([0.5, 0.0])  # best world 0 (x off by 0.5 m on both agents)
    it1[0, :2, 1] += 3.0
    it2 = pred.clone()
    it2[0, :2, 1] += torch.tensor([2.0, 0.0])  # best world 1 (x off by 2 m), world 0 worse
    it2[0, :2, 0] += 5.0
    it2[0, 2] = 1e3  # padded agent: masked out
    out = torch.stack([it1, it2])
    huber1 = 0.5 * 0.5**2 / 2  # per coordinate mean: x has 0.125, y has 0
    huber2 = (2.0 - 0.5) / 2
    loss = refinement_loss(out, gt, fut_mask, agent_mask, scored, beta=1.0)
    assert loss.item() == pytest.approx((huber1 + huber2) / 2, rel=1e-6)


def test_final_weight_selects_by_ade_plus_fde_and_adds_the_last_step_huber():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, :2, 0, :3, 1] += 0.8  # world 0: 0.8 m off on steps 0-2, exact end: ADE 0.6, FDE 0
    pred[0, :2, 1, 3, 1] += 2.0  # world 1: exact but the end 2 m off: ADE 0.5, FDE 2
    assert joint_best_world(pred, gt, fut_mask, scored).tolist() == [1]
    assert joint_best_world(pred, gt, fut_mask, scored, final_weight=1.0).tolist() == [0]
    huber = 0.5 * 0.8**2  # beta 1, |error| 0.8 on y at 3 of 4 steps, 0 at the end
    path = 3 * huber / (4 * 2)
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, beta=1.0, final_weight=1.0)
    assert loss.item() == pytest.approx(path, rel=1e-6)  # world 0's last step is exact: nothing added
    pred[0, :2, 0, 3, 0] += 0.4  # now world 0's end is 0.4 m off in x (ADE 0.7, FDE 0.4: still chosen)
    huber_end = 0.5 * 0.4**2
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, beta=1.0, final_weight=2.0)
    assert loss.item() == pytest.approx(path + huber_end / 8 + 2.0 * huber_end / 2, rel=1e-6)


def test_marginal_weight_adds_the_loss_of_every_agents_own_best_mode():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, 1, 0, :, 0] += 3.0  # world 0: agent 0 exact, agent 1 3 m off in x -> joint ADE 1.5 (the winner)
    pred[0, 0, 1, :, 0] += 5.0  # world 1: agent 0 5 m off, agent 1 1 m off      -> joint ADE 3.0
    pred[0, 1, 1, :, 0] += 1.0  # agent 1's own best mode is world 1's
    pred[0, 2] = 1e3  # padded agent: masked out
    joint = (3.0 - 0.5) * 4 / (2 * 2 * 4)  # Huber(3) on agent 1's x at 4 steps, over 2 agents x 4 steps x 2
    own = 0.5 * 1.0**2 * 4 / (2 * 2 * 4)  # agent 0's own mode exact; agent 1's 1 m off: Huber(1) = 0.5
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, beta=1.0)
    assert loss.item() == pytest.approx(joint, rel=1e-6)
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, beta=1.0, marginal_weight=2.0)
    assert loss.item() == pytest.approx(joint + 2.0 * own, rel=1e-6)
    two = [torch.cat([v, v]) for v in (gt, fut_mask, agent_mask, scored)]  # B = 2: the scene twice
    swapped = pred.flip(2)  # the second copy's worlds in the other order: the same winners, found per scene
    loss = refinement_loss(torch.cat([pred, swapped])[None], *two, beta=1.0, marginal_weight=2.0)
    assert loss.item() == pytest.approx(joint + 2.0 * own, rel=1e-6)


def test_laplace_nll_replaces_the_huber_loss_with_the_learned_per_step_scale():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, :2, 0, :, 0] += 0.5  # world 0 best: x off by 0.5 m at every step of both regressed agents
    pred[0, :2, 1] += 3.0
    log_scale = torch.zeros(4, 2)
    log_scale[:, 0] = torch.log(torch.tensor([0.25, 0.5, 1.0, 2.0]))  # b per step for x; b = 1 for y
    b = torch.tensor([0.25, 0.5, 1.0, 2.0])
    x_terms = torch.log(2 * b) + 0.5 / b
    y_terms = torch.full((4,), float(np.log(2.0)))  # |error| 0, b 1
    want = (x_terms.sum() + y_terms.sum()) / 8  # mean over the 4 steps x 2 coordinates (same for both agents)
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, log_scale=log_scale)
    assert loss.item() == pytest.approx(want.item(), rel=1e-6)
    assert laplace_nll(torch.zeros(1), torch.ones(1), torch.tensor([-50.0])).item() == pytest.approx(
        np.log(2e-6) + 1e6, rel=1e-6
    )  # the scale floor (1e-6 m) bounds the loss
    log_scale.requires_grad_(True)
    refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, log_scale=log_scale).backward()
    # d/dlog b of log(2b) + e/b = 1 - e/b: the scale moves towards the error (0.5 m on x, 0 on y)
    want_grad = torch.stack([1 - 0.5 / b, torch.ones(4)], -1) / 8
    assert torch.allclose(log_scale.grad, want_grad, atol=1e-6)


def test_distance_loss_is_half_the_winners_mean_displacement():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, :2, 0] += torch.tensor([0.3, 0.4])  # world 0: 0.5 m off at every step (a 3-4-5 triangle)
    pred[0, :2, 1] += 2.0
    pred[0, 2] = 1e3  # padded agent: masked out
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, distance=True)
    assert loss.item() == pytest.approx(0.25, rel=1e-5)
    pred[0, :2, 0, -1] += torch.tensor([0.3, 0.4])  # the end point now 1 m off: + final_weight x FDE / 2
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, final_weight=1.0, distance=True)
    assert loss.item() == pytest.approx((3 * 0.5 + 1.0) / 4 / 2 + 1.0 / 2, rel=1e-5)


def test_huber_mix_adds_the_huber_loss_to_an_l1_type_loss():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, :2, 0] += torch.tensor([0.3, 0.4])
    pred[0, :2, 1] += 2.0
    args = (pred[None], gt, fut_mask, agent_mask, scored)
    huber = refinement_loss(*args, beta=0.5)
    dist = refinement_loss(*args, distance=True)
    assert refinement_loss(*args, beta=0.5, distance=True, huber_mix=0.5).item() == pytest.approx(
        dist.item() + 0.5 * huber.item(), rel=1e-6
    )
    log_scale = torch.zeros(4, 2)
    lap = refinement_loss(*args, log_scale=log_scale)
    assert refinement_loss(*args, beta=0.5, log_scale=log_scale, huber_mix=2.0).item() == pytest.approx(
        lap.item() + 2.0 * huber.item(), rel=1e-6
    )
    from model.refiner.config import TrainConfig

    with pytest.raises(ValueError, match="huber_mix"):
        TrainConfig(huber_mix=1.0)  # the Huber loss itself: nothing to mix into


def test_laplace_loss_needs_the_networks_scale_which_gets_no_weight_decay():
    from model.refiner.config import RefinerConfig, TrainConfig
    from model.refiner.network import SRefiner
    from model.refiner.train import decays

    with pytest.raises(ValueError, match="loss_scale"):
        TrainConfig(loss="laplace")
    with pytest.raises(ValueError, match="loss_scale"):
        TrainConfig(model=RefinerConfig(loss_scale=True))
    net = SRefiner(RefinerConfig(loss_scale=True))
    assert net.log_scale is not None and tuple(net.log_scale.shape) == (30, 2)
    assert not decays("log_scale", net.log_scale) and SRefiner(RefinerConfig()).log_scale is None


def test_hide_history_keeps_the_present_and_hides_whole_agents(real_scenes):
    from model.data.scene import collate, hide_history

    batch = collate(real_scenes[:3])
    out = hide_history(batch, np.random.default_rng(0).random(batch.agent_mask.shape) < 0.5)
    hidden = ~out.hist_mask[..., :-1].any(-1) & batch.hist_mask[..., :-1].any(-1)
    assert 0 < hidden.sum() < batch.agent_mask.sum()  # some agents, not all
    np.testing.assert_array_equal(out.hist_mask[..., -1], batch.hist_mask[..., -1])
    kept = ~hidden
    np.testing.assert_array_equal(out.hist_mask[kept], batch.hist_mask[kept])
    assert not out.hist_xy[..., :-1, :][hidden].any()
    np.testing.assert_array_equal(out.pose, batch.pose)
    assert hide_history(batch, np.zeros_like(batch.agent_mask)).hist_mask.sum() == batch.hist_mask.sum()


def test_masked_future_steps_are_not_regressed():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 1, 1, 1)
    pred[0, 1, 0, 3] += 50.0
    fut_mask[0, 1, 3] = False
    assert refinement_loss(pred[None], gt, fut_mask, agent_mask, scored).item() == 0.0


def test_predictions_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    scenes = [rng.standard_normal((n, 6, 30, 2)).astype(np.float32) for n in (3, 5)]
    path = save_predictions(tmp_path, "LOC/vehicle_tracks_000", scenes, windows=[4, 7])
    assert path == tmp_path / "LOC" / "vehicle_tracks_000.npz"
    modes, offsets, windows = load_predictions(tmp_path, "LOC/vehicle_tracks_000")
    assert modes.shape == (8, 6, 30, 2) and offsets.tolist() == [0, 3, 8] and windows.tolist() == [4, 7]
    preds = Predictions(tmp_path, ["LOC/vehicle_tracks_000"])
    np.testing.assert_array_equal(preds.scene("LOC/vehicle_tracks_000", 7), scenes[1])
    batch = preds.batch([("LOC/vehicle_tracks_000", 7), ("LOC/vehicle_tracks_000", 4)], num_agents=6)
    assert batch.shape == (2, 6, 6, 30, 2)
    np.testing.assert_array_equal(batch[1, :3], scenes[0])
    assert not batch[1, 3:].any()
    with pytest.raises(FileNotFoundError):
        Predictions(tmp_path, ["LOC/vehicle_tracks_001"])


def test_predictions_round_trip_per_mode_embeddings(tmp_path):
    rng = np.random.default_rng(1)
    scenes = [rng.standard_normal((n, 6, 30, 2)).astype(np.float32) for n in (2, 4)]
    embeds = [rng.standard_normal((n, 6, 8)).astype(np.float32) for n in (2, 4)]
    save_predictions(tmp_path, "LOC/vehicle_tracks_000", scenes, windows=[1, 2], embeds=embeds)
    save_predictions(tmp_path, "LOC/vehicle_tracks_001", scenes, windows=[1, 2])
    preds = Predictions(tmp_path, ["LOC/vehicle_tracks_000", "LOC/vehicle_tracks_001"])
    got = preds.embeds([("LOC/vehicle_tracks_000", 2), ("LOC/vehicle_tracks_000", 1)], num_agents=5)
    assert got.shape == (2, 5, 6, 8) and got.dtype == np.float32
    np.testing.assert_allclose(got[0, :4], embeds[1], atol=2e-3)  # stored as float16
    assert not got[1, 2:].any()
    with pytest.raises(ValueError, match="no embeddings"):
        preds.embeds([("LOC/vehicle_tracks_001", 1)], num_agents=2)
    with pytest.raises(ValueError, match="one row per agent"):
        save_predictions(tmp_path, "LOC/vehicle_tracks_002", scenes, windows=[1, 2], embeds=embeds[::-1])


def test_per_sample_scale_offsets_the_winners_laplace_scale():
    gt, fut_mask, agent_mask, scored = _scene()
    pred = gt[:, :, None].repeat(1, 1, 2, 1, 1)
    pred[0, :2, 0, :, 0] += 0.5  # world 0 best, x off by 0.5 m
    pred[0, :2, 1] += 3.0
    log_scale = torch.zeros(4, 2)
    offset = torch.zeros(1, 1, 3, 2, 4)  # (I, B, A, K, T)
    offset[0, 0, 0, 0] = float(np.log(0.5))  # agent 0, world 0: b = 0.5 at every step
    offset[0, 0, 1, 1] = 5.0  # agent 1, world 1 (not the winner): ignored
    a0 = (np.log(2 * 0.5) + 0.5 / 0.5) * 4 + np.log(1.0) * 4  # x terms + y terms (|error| 0, b 0.5)
    a1 = (np.log(2.0) + 0.5) * 4 + np.log(2.0) * 4  # b = 1
    want = (a0 + a1) / 16  # 2 agents x 4 steps x 2 coordinates
    loss = refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, log_scale=log_scale, sample_log_scale=offset)
    assert loss.item() == pytest.approx(want, rel=1e-6)
    with pytest.raises(ValueError, match="log_scale"):
        refinement_loss(pred[None], gt, fut_mask, agent_mask, scored, sample_log_scale=offset)


def test_scale_head_starts_at_the_per_step_scale_and_leaves_the_modes_alone():
    from model.refiner.config import RefinerConfig, TrainConfig
    from model.refiner.network import SRefiner

    with pytest.raises(ValueError, match="scale_head"):
        TrainConfig(model=RefinerConfig(scale_head=True))
    cfg = RefinerConfig(dim=16, heads=2, loss_scale=True, scale_head=True, context=True)
    torch.manual_seed(0)
    net = SRefiner(cfg).eval()
    b, a, k, t, n_lanes = 1, 3, cfg.modes, cfg.fut_steps, 5
    g = torch.Generator().manual_seed(1)
    args = (
        torch.randn(b, a, k, t, 2, generator=g),
        torch.randn(b, a, io_spec.HIST_STEPS, 2, generator=g),
        torch.ones(b, a, io_spec.HIST_STEPS, dtype=torch.bool),
        torch.randn(b, a, 3, generator=g),
        torch.ones(b, a, dtype=torch.bool),
        torch.randn(b, n_lanes, cfg.lane_points, 2, generator=g),
        torch.zeros(b, n_lanes, cfg.lane_attr_dim),
        torch.ones(b, n_lanes, dtype=torch.bool),
    )
    with torch.no_grad():
        plain = net(*args)
        modes, offsets = net(*args, with_scale=True)
    assert torch.equal(plain, modes) and offsets.shape == (cfg.iters, b, a, k, t)
    assert torch.count_nonzero(offsets) == 0  # zero-initialised: log b = log_scale[t] at the start
    with pytest.raises(ValueError, match="scale_head"):
        SRefiner(RefinerConfig(dim=16, heads=2))(*args, with_scale=True)


def test_hide_lanes_masks_every_lane_and_leaves_the_rest(real_scenes):
    from model.data.scene import collate, hide_lanes

    batch = collate(real_scenes[:3])
    out = hide_lanes(batch)
    assert batch.lane_mask.any() and not out.lane_mask.any()
    assert out.lane_mask.shape == batch.lane_mask.shape and out.lane_mask.dtype == np.bool_
    np.testing.assert_array_equal(out.lanes, batch.lanes)
    np.testing.assert_array_equal(out.hist_xy, batch.hist_xy)  # and the input batch keeps its lanes (above)
