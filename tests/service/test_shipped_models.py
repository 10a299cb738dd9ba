"""The shipped ONNX models as a client sees them: GetModelInfo and the model_info metric agree with the sidecars."""

from __future__ import annotations

import json

import onnxruntime as ort
from helpers import ARTIFACTS
from svc_helpers import metric

from service._proto import refiner_pb2 as pb


def test_model_info_of_the_shipped_models_matches_their_sidecars(make_server):
    srv = make_server(model_dir=ARTIFACTS)
    info = srv.stub.GetModelInfo(pb.GetModelInfoRequest(), timeout=10)
    assert info.baseline.version != info.refiner.version
    for got in (info.baseline, info.refiner):
        side = json.loads((ARTIFACTS / f"{got.name}.json").read_text())
        assert (got.version, got.sha256) == (side["version"], side["sha256"]) and got.version != "0.0.0"
        labels = {
            "model": got.name,
            "version": side["version"],
            "sha256": side["sha256"],
            "onnxruntime": ort.__version__,
            "intra_op_threads": "1",
            "inter_op_threads": "1",
        }
        assert metric("srefiner_model_info", **labels) == 1
