"""The contract ties together: exported ONNX I/O == model.io_spec == what service.codec feeds; fresh stubs."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest

from model import io_spec
from service import codec
from service.engine import OnnxModel, check_contract
from service.errors import ContractError

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fixture_models", ROOT / "tests/service/fixture_models.py")
fixture_models = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fixture_models)


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    return fixture_models.export_fixtures(tmp_path_factory.mktemp("contract"))


def test_committed_stubs_are_fresh(tmp_path):
    subprocess.run(
        [sys.executable, str(ROOT / "scripts/gen_protos.py"), "--out", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    for f in sorted(tmp_path.iterdir()):
        assert (ROOT / "service/_proto" / f.name).read_text() == f.read_text(), f"stale stub {f.name}: run make protos"


@pytest.mark.parametrize("contract", [io_spec.BASELINE_CONTRACT, io_spec.REFINER_CONTRACT], ids=lambda c: c.name)
def test_exported_io_matches_contract(models, contract):
    sess = ort.InferenceSession(str(models / f"{contract.name}.onnx"), providers=["CPUExecutionProvider"])
    check_contract(sess, contract)
    assert [i.name for i in sess.get_inputs()] == [t.name for t in contract.inputs]
    for got, want in zip(sess.get_inputs(), contract.inputs, strict=True):
        assert [d if isinstance(d, int) else "dyn" for d in got.shape] == [
            a if isinstance(a, int) else "dyn" for a in want.axes
        ]


def test_codec_feeds_match_contract(models):
    from service._proto import refiner_pb2 as pb

    agent = pb.Agent(
        id=1,
        x=1.0,
        y=2.0,
        heading=0.3,
        modes_xy=[0.5] * codec.MODE_FLOATS,
        history_xy=[0.0] * (2 * io_spec.HIST_STEPS),
    )
    scene = pb.Scene(agents=[agent], lanes=[pb.Lane(points_xy=[0, 0, 45, 0])])
    feeds = codec.collate([codec.decode_scene(scene, 0, need_modes=True, need_history=True)])
    for contract in (io_spec.BASELINE_CONTRACT, io_spec.REFINER_CONTRACT):
        for t in contract.inputs:
            arr = feeds[t.name]
            assert arr.dtype == np.dtype(t.dtype), t.name
            assert [a for a in t.axes if isinstance(a, int)] == [
                arr.shape[i] for i, a in enumerate(t.axes) if isinstance(a, int)
            ], t.name
        OnnxModel(models, contract, 1, 1).run(feeds)
    assert feeds["lanes"].shape[1] == 3  # a 45 m lane becomes 3 pieces of 15 m


def test_engine_refuses_a_model_that_breaks_the_contract(models, tmp_path):
    import torch

    class WrongOutput(torch.nn.Module):
        def forward(self, modes, hist_xy, hist_mask, pose, agent_mask, lanes, lane_attr, lane_mask):  # noqa: ANN001
            used = hist_xy.sum() + hist_mask.sum() + pose.sum() + lanes.sum() + lane_attr.sum()
            used = (used + agent_mask.sum() + lane_mask.sum()) * 0.0
            return modes[..., :1] + used

    bad = io_spec.ModelContract(
        "refiner",
        io_spec.REFINER_CONTRACT.inputs,
        (io_spec.TensorSpec("refined", "float32", ("B", "A", 6, 30, 1)),),
    )
    from model.export import example_inputs, export_onnx

    export_onnx(WrongOutput(), bad, example_inputs(bad), tmp_path / "refiner.onnx", {"version": "bad"})
    with pytest.raises(ContractError, match="refined"):
        OnnxModel(tmp_path, io_spec.REFINER_CONTRACT, 1, 1)
    (tmp_path / "refiner.json").write_text((models / "refiner.json").read_text())
    with pytest.raises(ContractError, match="sha256"):
        OnnxModel(tmp_path, io_spec.REFINER_CONTRACT, 1, 1)


def test_feeds_picks_the_contract_inputs_in_order_and_names_a_missing_one():
    c = io_spec.REFINER_CONTRACT
    arrays = {n: np.zeros(1) for n in reversed(c.input_names)} | {"fut_xy": np.zeros(2)}
    del arrays["modes"]
    got = c.feeds(arrays, modes=np.ones(1))
    assert tuple(got) == c.input_names and got["modes"][0] == 1.0
    with pytest.raises(KeyError, match=r"refiner: missing inputs \['modes'\]"):
        c.feeds(arrays)
