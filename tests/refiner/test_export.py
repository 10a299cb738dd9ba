"""ONNX export of the scene-aware ExportWrapper; onnxruntime matches torch at unseen agent and lane counts, with
and without history."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort
import pytest
import torch

from model import io_spec
from model.export import export_onnx
from model.refiner.config import RefinerConfig
from model.refiner.network import ExportWrapper, SRefiner
from model.refiner.train import INPUTS

NAMES_IN = [t.name for t in io_spec.REFINER_CONTRACT.inputs]
NAMES_OUT = [t.name for t in io_spec.REFINER_CONTRACT.outputs]


@pytest.fixture(
    scope="module",
    params=[
        ("full", "edge_keys", 1),
        ("braid", "edge_keys", 1),
        ("full_static", "edge_bias", 1),
        ("full", "edge_bias", 3),
    ],
)
def exported(request, tmp_path_factory, real_scenes, inputs_of):
    torch.manual_seed(0)
    topology, tt_attention, segments = request.param
    cfg = RefinerConfig(
        topology=topology,
        context=True,
        heads=8,
        layers_per_iter=2 if segments == 1 else 1,
        shared_iterations=False,
        tt_attention=tt_attention,
        lane_topk=4 if tt_attention == "edge_bias" else 8,
        segments=segments,
    )
    wrapper = ExportWrapper(SRefiner(cfg)).eval()
    x = inputs_of(real_scenes[:2])
    path = tmp_path_factory.mktemp("onnx") / "refiner.onnx"
    export_onnx(wrapper, io_spec.REFINER_CONTRACT, {k: x[k].numpy() for k in INPUTS}, path, {})  # the shipped path
    return wrapper, ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def test_contract_names(exported):
    _, sess = exported
    assert [i.name for i in sess.get_inputs()] == NAMES_IN
    assert [o.name for o in sess.get_outputs()] == NAMES_OUT


@pytest.mark.parametrize(
    ("pick", "history"),
    [(slice(2, 5), True), (slice(5, 6), True), (slice(2, 5), False)],
    ids=["3-scenes", "1-scene-padded", "3-scenes-no-history"],
)
def test_onnxruntime_matches_torch(exported, real_scenes, inputs_of, pick, history):
    wrapper, sess = exported
    x = dict(inputs_of(real_scenes[pick]))
    if not history:  # a Refine request without history_xy: only the present step is valid
        x["hist_mask"] = torch.zeros_like(x["hist_mask"])
        x["hist_mask"][..., -1] = x["agent_mask"]
    if pick.start == 5:  # grow the agent and lane axes with padding beyond anything seen at export
        for k in ("modes", "hist_xy", "hist_mask", "pose", "agent_mask"):
            x[k] = torch.cat([x[k], torch.zeros(1, 3, *x[k].shape[2:], dtype=x[k].dtype)], 1)
        for k in ("lanes", "lane_attr", "lane_mask"):
            x[k] = torch.cat([x[k], torch.zeros(1, 40, *x[k].shape[2:], dtype=x[k].dtype)], 1)
    with torch.no_grad():
        ref = wrapper(*(x[k] for k in INPUTS)).numpy()
    (got,) = sess.run(None, {k: x[k].numpy() for k in INPUTS})
    assert got.shape == ref.shape == tuple(x["modes"].shape)
    assert float(np.abs(got - ref).max()) <= 1e-4
