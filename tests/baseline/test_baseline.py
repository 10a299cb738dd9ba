"""Baseline forecaster: equivariance, padding invariance, loss and a short overfit on real scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from model import io_spec
from model.baseline.loss import joint_displacement, joint_final_displacement, joint_wta_loss
from model.baseline.network import BaselineConfig, BaselineForecaster
from model.baseline.train import run_model
from model.data.scene import collate
from model.torch_batch import to_torch

torch.set_num_threads(1)
SMALL = BaselineConfig(width=32, heads=4, enc_layers=1, dec_layers=1)


def _transform(batch, theta: float, shift: np.ndarray):
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]], dtype=np.float32)
    out = batch.as_dict()
    for key in ("hist_xy", "fut_xy", "lanes"):
        out[key] = (out[key] @ rot.T + shift).astype(np.float32)
    pose = out["pose"].copy()
    pose[..., :2] = pose[..., :2] @ rot.T + shift
    pose[..., 2] += theta
    out["pose"] = pose
    return out, rot


def test_rotation_translation_equivariance(real_scenes):
    torch.manual_seed(0)
    model = BaselineForecaster(SMALL).eval()
    batch = collate(real_scenes[:3])
    shift = np.array([35.0, -12.0], dtype=np.float32)
    moved, rot = _transform(batch, 0.7, shift)
    with torch.no_grad():
        ref, logit_ref = run_model(model, batch)
        out, logit_out = model(*(torch.from_numpy(moved[n]) for n in io_spec.BASELINE_CONTRACT.input_names))
    expected = ref.numpy() @ rot.T + shift
    m = batch.agent_mask
    np.testing.assert_allclose(out.numpy()[m], expected[m], atol=2e-3)
    np.testing.assert_allclose(logit_out.numpy(), logit_ref.numpy(), atol=1e-4)


def test_padding_does_not_change_real_agents_nor_their_mode_embeddings(real_scenes):
    torch.manual_seed(0)
    model = BaselineForecaster(SMALL).eval()
    scene = real_scenes[0]
    tight = collate([scene])
    padded = collate([scene], min_agents=scene.num_agents + 7, min_lanes=scene.num_lanes + 9)
    with torch.no_grad():
        a, la = run_model(model, tight)
        b, lb, emb_pad = run_model(model, padded, with_embeddings=True)
        a_e, la_e, emb = run_model(model, tight, with_embeddings=True)
    np.testing.assert_allclose(b.numpy()[0, : scene.num_agents], a.numpy()[0], atol=1e-4)
    np.testing.assert_allclose(lb.numpy(), la.numpy(), atol=1e-4)
    torch.testing.assert_close(a_e, a, rtol=0, atol=0)  # the same modes and scores with the embeddings
    torch.testing.assert_close(la_e, la, rtol=0, atol=0)
    assert emb.shape == (1, scene.num_agents, io_spec.NUM_MODES, SMALL.width)
    assert (emb[0, :, 0] - emb[0, :, 1]).abs().amax() > 1e-3  # one embedding per mode, not per agent
    np.testing.assert_allclose(emb_pad.numpy()[0, : scene.num_agents], emb.numpy()[0], atol=1e-4)


def test_joint_selection_uses_whole_world():
    gt = torch.zeros(1, 2, io_spec.FUT_STEPS, 2)
    modes = torch.zeros(1, 2, io_spec.NUM_MODES, io_spec.FUT_STEPS, 2) + 5.0
    modes[0, 0, 1] = 0.0  # world 1 perfect for agent 0 only: mean 2.5
    modes[0, :, 2] = 1.0  # world 2 off by sqrt(2) for both: mean 1.41 -> best joint world
    d = joint_displacement(modes, gt, torch.ones(1, 2, io_spec.FUT_STEPS, dtype=torch.bool))
    assert int(d.argmin()) == 2
    assert float(d[0, 1]) == pytest.approx(0.5 * math.hypot(5, 5))


def test_final_weight_selects_the_world_with_the_better_end_point():
    """World 1 is closer on average (ADE 0.525 vs 0.6) but ends 1 m off; world 2 ends exactly on the truth."""
    T = io_spec.FUT_STEPS
    gt = torch.zeros(1, 1, T, 2)
    mask = torch.ones(1, 1, T, dtype=torch.bool)
    modes = torch.full((1, 1, io_spec.NUM_MODES, T, 2), 50.0)
    modes[0, 0, 1:3] = 0.0
    modes[0, 0, 1, :, 0] = 0.5 * (T - 1 - torch.arange(T)) / (T - 1) + 0.25  # 0.75 -> 0.25 m: ADE 0.5, FDE 0.25
    modes[0, 0, 1, -1, 0] = 1.0  # ...but the last step 1 m off
    modes[0, 0, 2, :, 0] = 1.2 * (T - 1 - torch.arange(T)) / (T - 1)  # 1.2 -> 0 m: ADE 0.6, FDE 0
    ade, fde = joint_displacement(modes, gt, mask), joint_final_displacement(modes, gt, mask)
    assert int(ade.argmin()) == 1 and int(fde.argmin()) == 2
    assert float(fde[0, 1]) == pytest.approx(1.0) and float(fde[0, 2]) == pytest.approx(0.0, abs=1e-6)
    logits = torch.zeros(1, io_spec.NUM_MODES)
    _, by_ade = joint_wta_loss(modes, logits, gt, mask, final_weight=0.0)
    _, by_both = joint_wta_loss(modes, logits, gt, mask, final_weight=1.0)
    assert by_ade["reg"] == pytest.approx(_huber(modes[0, 0, 1], gt[0, 0]), rel=1e-5)
    assert by_both["reg"] == pytest.approx(_huber(modes[0, 0, 2], gt[0, 0]), rel=1e-5)


def _huber(pred: torch.Tensor, target: torch.Tensor) -> float:
    """Huber loss summed over x and y, averaged over steps (the loss's normalisation)."""
    return float(torch.nn.functional.smooth_l1_loss(pred, target, reduction="sum")) / pred.shape[0]


def test_short_overfit_reduces_loss(real_scenes):
    torch.manual_seed(0)
    model = BaselineForecaster(SMALL)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    batch = collate(real_scenes[:4])
    t = to_torch(batch)
    mask = t["fut_mask"] & t["agent_mask"][..., None]
    losses = []
    for _ in range(60):
        modes, logits = run_model(model, batch)
        loss, _ = joint_wta_loss(modes, logits, t["fut_xy"], mask)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.4 * losses[0]


def test_answer_does_not_depend_on_the_rest_of_the_batch(real_scenes):
    """Lanes that share end points tie in the top-k lane choice; ties must resolve the same for any padding."""
    torch.manual_seed(0)
    model = BaselineForecaster(SMALL).eval()
    alone = collate(real_scenes[:1])
    mixed = collate(real_scenes[:1] + real_scenes[1:5])
    with torch.no_grad():
        a, _ = run_model(model, alone)
        b, _ = run_model(model, mixed)
    n = real_scenes[0].num_agents
    np.testing.assert_allclose(b.numpy()[0, :n], a.numpy()[0], atol=1e-4)


def test_final_reg_weight_adds_the_last_step_huber_of_the_winner():
    """One agent, every step 0.5 m off in x except the last, 3 m off: Huber 0.125 per step, 2.5 at the end."""
    T = io_spec.FUT_STEPS
    gt = torch.zeros(1, 1, T, 2)
    mask = torch.ones(1, 1, T, dtype=torch.bool)
    modes = torch.full((1, 1, io_spec.NUM_MODES, T, 2), 50.0)
    modes[0, 0, 0] = 0.0
    modes[0, 0, 0, :, 0] = 0.5
    modes[0, 0, 0, -1, 0] = 3.0
    logits = torch.zeros(1, io_spec.NUM_MODES)
    path = ((T - 1) * 0.125 + 2.5) / T
    _, plain = joint_wta_loss(modes, logits, gt, mask, final_weight=1.0)
    _, weighted = joint_wta_loss(modes, logits, gt, mask, final_weight=1.0, final_reg_weight=2.0)
    assert plain["reg"] == pytest.approx(path, rel=1e-6)
    assert weighted["reg"] == pytest.approx(path + 2.0 * 2.5, rel=1e-6)


@pytest.mark.parametrize("far", [1.0, 300.0])
def test_nearest_lanes_keep_index_order_on_exact_ties_at_any_distance(far):
    """Lanes sharing end points tie exactly. Far from an agent the old `+1e-6 * index` tie-break vanished in
    float32 and torch.topk ordered the tie arbitrarily, unlike onnxruntime's TopK (lower index first): the
    torch baseline then differed from the shipped ONNX by up to 0.55 m on FT validation scenes."""
    from model.baseline.layers import gather_topk_lanes

    lane = torch.stack([torch.linspace(0.0, 9.0, 10), torch.full((10,), far)], -1)
    lanes = torch.stack([lane + 50.0, lane, lane, lane, lane.flip(0), lane])[None]  # lanes 1..5 tie
    idx, dist, valid = gather_topk_lanes(torch.zeros(1, 1, 2), lanes, torch.ones(1, 6, dtype=torch.bool), 4)
    assert idx[0, 0].tolist() == [1, 2, 3, 4] and valid.all()


@pytest.mark.parametrize(
    "worlds,keys,with_node", [(1, 17, False), (1, 5, True), (6, 10, True), (6, 17, False), (5, 7, True)]
)
def test_relative_attention_is_the_einsum_it_replaces(worlds: int, keys: int, with_node: bool):
    """The batched-MatMul attention computes the definition (written as einsum) on random tensors with masks,
    including a row with no valid key; every axis has its own size (B 2, A 3, heads 2, head width 16, worlds and
    keys as given), so a wrong permute fails on shape or value, never broadcasts silently."""
    from model.baseline.layers import RelativeAttention
    from model.nn.attention import masked_softmax

    torch.manual_seed(0)
    att = RelativeAttention(32, 2).eval()
    b, a = 2, 3
    x = torch.randn(b, worlds, a, 32)
    pair = torch.randn(b, a, keys, 32)
    node = torch.randn(b, worlds, keys, 32) if with_node else None
    mask = torch.rand(b, a, keys) > 0.4
    mask[0, 1] = False  # no valid key
    with torch.no_grad():
        got = att(x, pair, mask, node)
        q = att._split(att.q(x)) * att.d**-0.5
        kp, vp = att._split(att.k_pair(pair)), att._split(att.v_pair(pair))
        logits = torch.einsum("bwihd,bijhd->bwhij", q, kp)
        if node is not None:
            kn, vn = att._split(att.k_node(node)), att._split(att.v_node(node))
            logits = logits + torch.einsum("bwihd,bwjhd->bwhij", q, kn)
        w = masked_softmax(logits, mask.unsqueeze(1).unsqueeze(2))
        out = torch.einsum("bwhij,bijhd->bwihd", w, vp)
        if node is not None:
            out = out + torch.einsum("bwhij,bwjhd->bwihd", w, vn)
        want = att.out(out.flatten(-2))
    assert got.shape == (b, worlds, a, 32)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
