"""Baseline refinement stage: zero-offset start, end-point heading, frame invariance, freezing, ONNX parity."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from model import io_spec
from model.baseline.network import BaselineConfig, BaselineForecaster, end_pose
from model.baseline.train import freeze_all_but, load_initial_weights, run_model
from model.data.scene import collate
from model.export import export_onnx, parity_max_abs_err

torch.set_num_threads(1)
SMALL = BaselineConfig(width=32, heads=4, enc_layers=1, dec_layers=1)
REFINE = replace(SMALL, refine_stage=True)


def _active_refiner(seed: int = 0) -> BaselineForecaster:
    """A refine-stage model whose offset head is not zero (a freshly built one adds exactly nothing)."""
    torch.manual_seed(seed)
    model = BaselineForecaster(REFINE).eval()
    torch.nn.init.normal_(model.refine.head[-1].weight, std=0.5)
    return model


def test_refine_stage_starts_exactly_at_the_first_stage(real_scenes):
    torch.manual_seed(0)
    first = BaselineForecaster(SMALL).eval()
    both = BaselineForecaster(REFINE).eval()
    load_initial_weights(both, first.state_dict())
    batch = collate(real_scenes[:3])
    with torch.no_grad():
        a, la = run_model(first, batch)
        b, lb = run_model(both, batch)
        torch.nn.init.normal_(both.refine.head[-1].weight, std=0.5)
        c, _ = run_model(both, batch)
    assert torch.equal(a, b) and torch.equal(la, lb)
    m = torch.from_numpy(batch.agent_mask)
    assert (c - a)[m].abs().max() > 0.1, "a non-zero offset head must move the proposals"


def test_end_pose_heading_of_straight_bent_and_stopped_paths():
    t = torch.arange(1, io_spec.FUT_STEPS + 1, dtype=torch.float32) * 0.2  # 2 m/s
    along_x = torch.stack([t, torch.zeros_like(t)], -1)
    along_y = torch.stack([torch.zeros_like(t), -t], -1)
    stopped = torch.full((io_spec.FUT_STEPS, 2), 0.01)
    pose = end_pose(torch.stack([along_x, along_y, stopped]))
    np.testing.assert_allclose(pose[:, :2].numpy(), [[6.0, 0.0], [0.0, -6.0], [0.01, 0.01]], atol=1e-5)
    np.testing.assert_allclose(pose[:, 2].numpy(), [0.0, -math.pi / 2, 0.0], atol=1e-6)


def test_refined_forecast_turns_and_moves_with_the_scene(real_scenes):
    model = _active_refiner()
    batch = collate(real_scenes[:3])
    theta, shift = 0.7, np.array([35.0, -12.0], dtype=np.float32)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]], dtype=np.float32)
    moved = batch.as_dict()
    for key in ("hist_xy", "lanes"):
        moved[key] = (moved[key] @ rot.T + shift).astype(np.float32)
    moved["pose"] = moved["pose"].copy()
    moved["pose"][..., :2] = moved["pose"][..., :2] @ rot.T + shift
    moved["pose"][..., 2] += theta
    with torch.no_grad():
        ref, _ = run_model(model, batch)
        out, _ = model(*(torch.from_numpy(moved[n]) for n in io_spec.BASELINE_CONTRACT.input_names))
    m = batch.agent_mask
    np.testing.assert_allclose(out.numpy()[m], (ref.numpy() @ rot.T + shift)[m], atol=2e-3)


def test_refined_answer_does_not_depend_on_padding_or_batch(real_scenes):
    model = _active_refiner()
    scene = real_scenes[0]
    n = scene.num_agents
    with torch.no_grad():
        alone, _ = run_model(model, collate([scene]))
        padded, _ = run_model(model, collate([scene], min_agents=n + 7, min_lanes=scene.num_lanes + 9))
        mixed, _ = run_model(model, collate(real_scenes[:5]))
    np.testing.assert_allclose(padded.numpy()[0, :n], alone.numpy()[0], atol=1e-4)
    np.testing.assert_allclose(mixed.numpy()[0, :n], alone.numpy()[0], atol=1e-4)


def test_initial_weights_may_lack_only_the_refine_stage():
    first = BaselineForecaster(SMALL).state_dict()
    both = BaselineForecaster(REFINE)
    with pytest.raises(ValueError, match="missing"):
        load_initial_weights(both, {k: v for k, v in first.items() if not k.startswith("head.")})
    with pytest.raises(ValueError, match="unexpected"):
        load_initial_weights(BaselineForecaster(SMALL), both.state_dict())


def test_train_only_freezes_everything_else():
    model = BaselineForecaster(REFINE)
    freeze_all_but(model, "refine.")
    names = {n for n, p in model.named_parameters() if p.requires_grad}
    assert names and all(n.startswith("refine.") for n in names)
    assert len(names) < len(list(model.parameters()))
    with pytest.raises(ValueError, match="matches no parameter"):
        freeze_all_but(model, "nonexistent.")


def test_refine_stage_exports_to_onnx_with_parity(real_scenes, tmp_path):
    model = _active_refiner()
    inputs = {k: v for k, v in collate(real_scenes[:2]).as_dict().items() if k in io_spec.BASELINE_CONTRACT.input_names}
    path = tmp_path / "baseline.onnx"
    export_onnx(model, io_spec.BASELINE_CONTRACT, inputs, path, {"version": "test"})
    other = {k: v for k, v in collate(real_scenes[2:7]).as_dict().items() if k in io_spec.BASELINE_CONTRACT.input_names}
    assert parity_max_abs_err(model, io_spec.BASELINE_CONTRACT, path, other) < 1e-3
