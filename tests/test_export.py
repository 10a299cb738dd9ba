"""export_onnx: checker-valid ONNX with contract names, dynamic axes, sidecar sha256, torch parity."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import onnx
import pytest

from model import io_spec
from model.baseline.network import BaselineConfig
from model.export import example_inputs, export_onnx, parity_max_abs_err
from model.io_spec import sha256_file

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fixture_models", ROOT / "tests/service/fixture_models.py")
fixture_models = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fixture_models)

CASES = [
    (io_spec.REFINER_CONTRACT, fixture_models.TinyRefiner),
    (io_spec.BASELINE_CONTRACT, fixture_models.TinyBaseline),
]


@pytest.mark.parametrize(("contract", "cls"), CASES, ids=["refiner", "baseline"])
def test_export_parity_sidecar_and_dynamic_axes(tmp_path, contract, cls):
    module = cls()
    path = tmp_path / f"{contract.name}.onnx"
    side = export_onnx(module, contract, example_inputs(contract), path, {"version": "1.2", "training_data": "x"})
    model = onnx.load(str(path))
    assert model.opset_import[0].version == 17
    assert [i.name for i in model.graph.input] == [t.name for t in contract.inputs]
    assert [o.name for o in model.graph.output] == [t.name for t in contract.outputs]
    on_disk = json.loads(path.with_suffix(".json").read_text())
    assert on_disk == side and side["sha256"] == sha256_file(path) and side["version"] == "1.2"
    assert (side["num_modes"], side["fut_steps"], side["training_data"]) == (6, 30, "x")
    for b, a, lanes in ((1, 1, 1), (3, 17, 40)):  # sizes other than the export example
        err = parity_max_abs_err(module, contract, path, example_inputs(contract, b, a, lanes, seed=b))
        assert err < 1e-4


def test_parity_detects_a_different_module(tmp_path):
    c = io_spec.REFINER_CONTRACT
    path = tmp_path / "refiner.onnx"
    export_onnx(fixture_models.TinyRefiner(), c, example_inputs(c), path, {})
    other = fixture_models.TinyRefiner()
    with __import__("torch").no_grad():
        other.mlp[2].bias += 1.0
    assert parity_max_abs_err(other, c, path, example_inputs(c)) > 0.05
    assert np.isfinite(parity_max_abs_err(fixture_models.TinyRefiner(), c, path, example_inputs(c)))


def test_export_refuses_a_module_that_ignores_inputs(tmp_path):
    import torch

    class IgnoresLanes(torch.nn.Module):
        def forward(self, modes, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask):  # noqa: ANN001
            return modes + pose.sum() * 0.0 + hist_xy.sum() * 0.0 + hist_mask.float().sum() * 0.0

    c = io_spec.REFINER_CONTRACT
    with pytest.raises(ValueError, match="unused inputs"):
        export_onnx(IgnoresLanes(), c, example_inputs(c), tmp_path / "refiner.onnx", {})


def test_baseline_onnx_is_finite_on_zero_length_and_padded_lanes(tmp_path, real_scenes):
    """ONNX has no Atan2; the exported heading of a (0, 0) direction (a zero-length lane, or a lane row that
    batching pads) used to be NaN in onnxruntime and 0 in torch, which turned whole scenes into INTERNAL
    answers when a scene with fewer lanes than the top-k was batched with a larger one."""
    import torch

    from model.baseline.network import BaselineForecaster
    from service.codec import SceneArrays, collate

    torch.manual_seed(0)
    net = BaselineForecaster(BaselineConfig(refine_stage=True)).eval()
    c = io_spec.BASELINE_CONTRACT
    path = tmp_path / "baseline.onnx"
    export_onnx(net, c, example_inputs(c), path, {})
    few, many = real_scenes[0], real_scenes[1]
    lanes = few.lanes[:3].copy()
    lanes[1] = lanes[1, :1]  # a zero-length lane: every point the same
    arrays = [
        SceneArrays(few.track_ids, few.pose, None, few.hist_xy, few.hist_mask, lanes, few.lane_attr[:3]),
        SceneArrays(many.track_ids, many.pose, None, many.hist_xy, many.hist_mask, many.lanes, many.lane_attr),
    ]
    feeds = collate(arrays)  # scene 0: 3 real lanes (< top-k) padded to scene 1's lane count
    assert feeds["lane_mask"][0].sum() == 3 < BaselineConfig().lane_topk
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(None, {t.name: feeds[t.name] for t in c.inputs})
    assert all(np.isfinite(g).all() for g in got)
    assert parity_max_abs_err(net, c, path, {t.name: feeds[t.name] for t in c.inputs}) < 1e-4


def test_default_version_names_semver_training_data_and_date(tmp_path):
    import datetime

    from model.data.split import TRAINING_DATA
    from model.export import MODEL_SEMVER, model_version

    day = datetime.date(2026, 12, 16)
    assert model_version("refiner", day) == f"{MODEL_SEMVER['refiner']}+interaction-train.20261216"
    path = tmp_path / "refiner.onnx"
    side = export_onnx(
        fixture_models.TinyRefiner(), io_spec.REFINER_CONTRACT, example_inputs(io_spec.REFINER_CONTRACT), path, {}
    )
    assert side["version"] == model_version("refiner") and side["training_data"] == TRAINING_DATA


def test_a_model_of_your_own_gets_the_version_you_give_and_a_malformed_one_is_refused():
    import datetime

    from model.export import model_version

    day = datetime.date(2026, 12, 17)
    assert model_version("refiner", day, "0.8.0") == "0.8.0+interaction-train.20261217"
    for bad in ("", "0.8", "v0.8.0", "0.8.0-rc1", "01.2.3", "1.2.3+x", "1.2.1\u0662"):
        with pytest.raises(ValueError, match="MAJOR.MINOR.PATCH"):
            model_version("refiner", day, bad)


def test_export_cli_refuses_a_malformed_version_and_one_version_for_two_models(capsys):
    import argparse

    from model.export import register, run

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    with pytest.raises(SystemExit):
        parser.parse_args(["export", "--refiner-ckpt", "r.pt", "--version", "0.8"])
    assert "MAJOR.MINOR.PATCH" in capsys.readouterr().err
    args = parser.parse_args(["export", "--baseline-ckpt", "b.pt", "--refiner-ckpt", "r.pt", "--version", "0.8.0"])
    with pytest.raises(SystemExit, match="one model"):
        run(args)


def test_the_given_version_reaches_the_sidecar(tmp_path, monkeypatch):
    """`srefiner export --refiner-ckpt ... --version 0.1.0` writes 0.1.0+<tag>.<date> into refiner.json."""
    import argparse

    import model.refiner.network as refiner_network
    from model.export import model_version, register, run

    monkeypatch.setattr(refiner_network, "build_from_checkpoint", lambda ckpt: (fixture_models.TinyRefiner(), {}))
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    run(parser.parse_args(["export", "--refiner-ckpt", "x.pt", "--out", str(tmp_path), "--version", "0.1.0"]))
    side = json.loads((tmp_path / "refiner.json").read_text())
    assert side["version"] == model_version("refiner", semver="0.1.0") and side["metadata"]["checkpoint"] == "x.pt"


def test_shipped_sidecars_carry_meaningful_versions():
    """Each shipped model's sidecar says which model it is (semver), what it was trained on and when it was
    exported; the two models are told apart by more than their hashes."""
    import re

    from model.export import MODEL_SEMVER

    sides = {n: json.loads((ROOT / "artifacts" / f"{n}.json").read_text()) for n in MODEL_SEMVER}
    for name, side in sides.items():
        assert re.fullmatch(rf"{re.escape(MODEL_SEMVER[name])}\+interaction-train\.20\d{{6}}", side["version"])
        assert side["training_data"].startswith("INTERACTION")
        assert side["sha256"] == sha256_file(ROOT / "artifacts" / side["onnx_file"])


def test_simplifier_leaves_rank_3_linear_layers_unrewritten(tmp_path):
    """`SKIPPED_SIMPLIFIER_PASSES`: a Linear on a (B, N, C) input stays MatMul + Add, not Reshape + Gemm +
    Reshape with its shape kernels (the refiner's MLPs go 2-D themselves, `model.nn.embedding.on_rows`)."""
    import warnings

    import torch

    from model.export import simplified

    layer = torch.nn.Linear(8, 4).eval()
    path = tmp_path / "linear.onnx"
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchScript-exporter deprecation
        axes = {"x": {0: "b", 1: "n"}}
        torch.onnx.export(layer, (torch.randn(2, 3, 8),), str(path), input_names=["x"], dynamic_axes=axes, dynamo=False)
    ops = [n.op_type for n in simplified(onnx.load(str(path))).graph.node]
    assert sorted(ops) == ["Add", "MatMul"], ops
