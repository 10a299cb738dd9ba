"""Hostile input: a bounded part of `srefiner fuzz` against an in-process server (0 UNKNOWN/INTERNAL, still
correct afterwards), a property-based test of the codec, and the lane bomb answered fast and cheaply."""

from __future__ import annotations

import resource
import time

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from model import io_spec
from service import codec
from service._proto import refiner_pb2 as pb
from tools.fuzz import run_fuzz, valid_scene

FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32), st.sampled_from([1e6, -1e6, 0.0]))


def test_two_thousand_malformed_requests_get_no_unknown_or_internal(server):
    report = run_fuzz(server.channel, 2000, seed=7)
    assert report["unknown_or_internal"] == 0, report["failures"]
    assert report["valid_request_unchanged"] and report["health_serving"]
    assert report["rpc_codes"].get("INVALID_ARGUMENT", 0) > 300  # unparsable bytes and oversized requests
    assert report["scene_codes"].get("INVALID_ARGUMENT", 0) > 800  # malformed scenes, each named


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    field=st.sampled_from(["x", "y", "heading", "length", "width", "modes", "history", "lane", "lane_width"]),
    value=FLOATS,
    cut=st.integers(0, 400),
)
def test_codec_decodes_or_names_the_field_never_anything_else(field, value, cut):
    sc = valid_scene(np.random.default_rng(0), "h", agents=3)
    a = sc.agents[1]
    if field in ("x", "y", "heading", "length", "width"):
        setattr(a, field, value)
    elif field == "modes":
        a.modes_xy[cut % len(a.modes_xy)] = value
        del a.modes_xy[len(a.modes_xy) - cut % 7 :]
    elif field == "history":
        a.history_xy[cut % len(a.history_xy)] = value
    elif field == "lane":
        sc.lanes[0].points_xy.extend([value, value] * (cut % 5))
    else:
        sc.lanes[1].width = value
    try:
        arr = codec.decode_scene(sc, 0, need_modes=True, need_history=False)
    except codec.Invalid as e:
        assert e.violations and e.violations[0][0].startswith("scenes[0].")
        return
    for x in (arr.pose, arr.modes, arr.hist_xy, arr.lanes, arr.lane_attr):
        assert np.isfinite(x).all() and (np.abs(x) <= io_spec.MAX_ABS_COORD).all()


def test_lane_bomb_is_refused_fast_and_without_memory(server):
    sc = valid_scene(np.random.default_rng(0), "bomb", agents=1)
    del sc.lanes[:]
    sc.lanes.add().points_xy.extend([-9e4, -9e4, 9e4, 9e4] * 250)  # 1,000 points, ~1e7 pieces if resampled
    req = pb.RefineRequest(scenes=[sc])
    server.stub.Refine(req, timeout=10)  # warm the path
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.monotonic()
    res = server.stub.Refine(req, timeout=10).results[0]
    elapsed = time.monotonic() - t0
    growth_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
    assert res.status.code == 3 and "lane pieces" in res.status.message
    assert elapsed < 0.1 and growth_mb < 50


def test_shipped_models_answer_malformed_requests_without_internal(make_server):
    """The same fuzz against the shipped ONNX models (the fixture models above cannot produce NaN): seed 0's
    first 1,700 cases include Predict requests with zero-length lanes and scenes with fewer lanes than the
    baseline's top-k batched with larger ones, which the baseline ONNX used to answer with NaN (INTERNAL)."""
    from helpers import ARTIFACTS

    srv = make_server(model_dir=ARTIFACTS)
    report = run_fuzz(srv.channel, 1700, seed=0)
    assert report["unknown_or_internal"] == 0, report["failures"]
    assert report["valid_request_unchanged"] and report["health_serving"]
