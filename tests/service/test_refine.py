"""Round trips against direct onnxruntime, per-scene INVALID_ARGUMENT fields, INTERNAL on NaN output."""

from __future__ import annotations

import grpc
import numpy as np
import onnxruntime as ort
import pytest
from svc_helpers import metric, synthetic_scene

from model import io_spec
from model.data.scene import collate
from service._proto import refiner_pb2 as pb
from service.client import result_arrays, scene_to_proto

K, T, H = io_spec.NUM_MODES, io_spec.FUT_STEPS, io_spec.HIST_STEPS
INVALID, INTERNAL = 3, 13


def _direct(model_dir, name: str, feeds: dict) -> list[np.ndarray]:
    sess = ort.InferenceSession(str(model_dir / f"{name}.onnx"), providers=["CPUExecutionProvider"])
    return sess.run(None, feeds)


def _real_proto(scene, modes):
    return scene_to_proto(
        f"{scene.recording}#{scene.window}",
        scene.track_ids,
        scene.pose,
        modes,
        scene.hist_xy,
        scene.hist_mask,
        scene.lanes,
        scene.lane_attr,
        scene.size,
    )


def test_refine_round_trip_equals_onnxruntime(server, model_dir, real_scenes):
    scenes = real_scenes[:3]
    rng = np.random.default_rng(0)
    modes = [s.pose[:, None, None, :2] + rng.normal(0, 2, (s.num_agents, K, T, 2)).astype(np.float32) for s in scenes]
    resp = server.stub.Refine(
        pb.RefineRequest(scenes=[_real_proto(s, m) for s, m in zip(scenes, modes, strict=True)]), timeout=10
    )
    assert resp.refiner.version == "test-0" and len(resp.refiner.sha256) == 64
    for s, mo, res in zip(scenes, modes, resp.results, strict=True):
        assert res.status.code == 0, res.status.message
        got = result_arrays(res)
        np.testing.assert_array_equal(got["ids"], s.track_ids)
        feeds = io_spec.REFINER_CONTRACT.feeds(collate([s]).as_dict(), modes=mo[None])
        want = _direct(model_dir, "refiner", feeds)[0][0]
        np.testing.assert_allclose(got["refined"], want, atol=1e-4)
        assert not np.allclose(got["refined"], mo, atol=1e-3)  # the model changed something


def test_refine_without_history_uses_only_the_present_pose(server, model_dir, real_scenes):
    s = real_scenes[0]
    modes = s.pose[:, None, None, :2] + np.zeros((s.num_agents, K, T, 2), np.float32)
    no_hist = scene_to_proto("no-history", s.track_ids, s.pose, modes, None, None, s.lanes, s.lane_attr, s.size)
    resp = server.stub.Refine(pb.RefineRequest(scenes=[no_hist, _real_proto(s, modes)]), timeout=10)
    blind, seen = (result_arrays(r)["refined"] for r in resp.results)
    present_only = np.zeros((1, s.num_agents, H), bool)
    present_only[..., -1] = True
    hist_xy = np.broadcast_to(s.pose[None, :, None, :2], (1, s.num_agents, H, 2)).astype(np.float32)
    feeds = {
        "modes": modes[None],
        "hist_xy": hist_xy,
        "hist_mask": present_only,
        "pose": s.pose[None],
        "agent_mask": np.ones((1, s.num_agents), bool),
        "lanes": s.lanes[None],
        "lane_attr": s.lane_attr[None],
        "lane_mask": np.ones((1, s.num_lanes), bool),
    }
    np.testing.assert_allclose(blind, _direct(model_dir, "refiner", feeds)[0][0], atol=1e-4)
    assert np.abs(seen - blind).max() > 1e-3  # the history a client sends reaches the refiner


def test_predict_runs_baseline_then_refiner(server, model_dir, real_scenes):
    s = real_scenes[0]
    resp = server.stub.Predict(pb.PredictRequest(scenes=[_real_proto(s, None)]), timeout=10)
    res = resp.results[0]
    assert res.status.code == 0, res.status.message
    got = result_arrays(res)
    feeds = io_spec.BASELINE_CONTRACT.feeds(collate([s]).as_dict())
    modes, logits = _direct(model_dir, "baseline", feeds)
    np.testing.assert_allclose(got["baseline"], modes[0], atol=1e-4)
    refined = _direct(model_dir, "refiner", io_spec.REFINER_CONTRACT.feeds(feeds, modes=modes))
    np.testing.assert_allclose(got["refined"], refined[0][0], atol=1e-4)
    np.testing.assert_allclose(got["mode_probs"].sum(), 1.0, atol=1e-5)
    assert resp.baseline.sha256 and resp.refiner.sha256


def _mutate(kind: str) -> pb.Scene:
    sc = synthetic_scene("bad", agents=4)
    a = sc.agents[1]
    if kind == "nan":
        a.modes_xy[2 * T * 2 + 5] = float("nan")
    elif kind == "inf_pose":
        a.x = float("inf")
    elif kind == "horizon":
        del a.modes_xy[-K * 2 :]
    elif kind == "k_mismatch":
        del a.modes_xy[-T * 2 :]
    elif kind == "too_many_agents":
        sc = synthetic_scene("bad", agents=io_spec.MAX_AGENTS + 1)
    elif kind == "too_many_lanes":
        sc = synthetic_scene("bad", agents=2, lanes=io_spec.MAX_LANES + 1)
    elif kind == "empty":
        del sc.agents[:]
    elif kind == "duplicate":
        a.id = sc.agents[0].id
    elif kind == "history":
        del a.history_xy[-2:]
    elif kind == "history_after_none":  # agent 0 sends none (Refine allows it), agent 1 a short one
        del sc.agents[0].history_xy[:]
        del a.history_xy[-2:]
    elif kind == "lane":
        del sc.lanes[0].points_xy[2:]
    elif kind == "inf_lane_width":
        sc.lanes[2].width = float("inf")
    elif kind == "nan_length":
        a.length = float("nan")
    elif kind == "negative_width":
        a.width = -1.8
    elif kind == "nan_heading":
        a.heading = float("nan")
    elif kind == "nan_mode_prob":
        a.mode_probs.extend([0.2] * (K - 1) + [float("nan")])
    elif kind == "scene_probs":
        sc.mode_probs.extend([0.5, 0.5])
    elif kind == "lane_bomb":  # 100 points alternating between far corners: ~1e6 pieces if resampled
        del sc.lanes[:]
        sc.lanes.add().points_xy.extend([-9e4, -9e4, 9e4, 9e4] * 50)
    elif kind == "lane_points":
        sc.lanes[0].points_xy.extend([0.0] * 2 * io_spec.MAX_LANE_POINTS_PER_SCENE)
    return sc


CASES = [
    ("nan", "scenes[1].agents[1].modes_xy[2]", "non-finite"),
    ("inf_pose", "scenes[1].agents[1].x", "non-finite"),
    ("nan_heading", "scenes[1].agents[1].heading", "non-finite"),
    ("inf_lane_width", "scenes[1].lanes[2].width", "must be in (0, 100] m"),
    ("nan_length", "scenes[1].agents[1].length", "must be in (0, 100] m"),
    ("negative_width", "scenes[1].agents[1].width", "must be in (0, 100] m"),
    ("nan_mode_prob", "scenes[1].agents[1].mode_probs[5]", "probability"),
    ("scene_probs", "scenes[1].mode_probs", "expected 6 mode probabilities"),
    ("lane_bomb", "scenes[1].lanes", "lane pieces"),
    ("lane_points", "scenes[1].lanes", "lane points > limit"),
    ("horizon", "scenes[1].agents[1].modes_xy", "wrong horizon"),
    ("k_mismatch", "scenes[1].agents[1].modes_xy", "K mismatch"),
    ("too_many_agents", "scenes[1].agents", "129 agents"),
    ("too_many_lanes", "scenes[1].lanes", "1025 lanes"),
    ("empty", "scenes[1].agents", "empty scene"),
    ("duplicate", "scenes[1].agents[1].id", "duplicate"),
    ("lane", "scenes[1].lanes[0].points_xy", "N >= 2"),
    ("history", "scenes[1].agents[1].history_xy", "wrong history length"),
    ("history_after_none", "scenes[1].agents[1].history_xy", "wrong history length"),  # 6c111be named agents[0]
]


@pytest.mark.parametrize(("kind", "field", "text"), CASES, ids=[c[0] for c in CASES])
def test_invalid_scene_names_field_and_spares_the_others(server, kind, field, text):
    before = metric("srefiner_rejections_total", reason="invalid")
    req = pb.RefineRequest(scenes=[synthetic_scene("ok0"), _mutate(kind), synthetic_scene("ok2", seed=2)])
    resp = server.stub.Refine(req, timeout=10)
    bad = resp.results[1].status
    assert bad.code == INVALID
    assert bad.violations[0].field == field, bad
    assert text in bad.message
    assert len(resp.results[1].agents) == 0
    assert [resp.results[i].status.code for i in (0, 2)] == [0, 0]
    assert metric("srefiner_rejections_total", reason="invalid") == before + 1


@pytest.mark.parametrize(
    ("cut", "text"), [(H * 2, "required by Predict"), (2, "history length")], ids=["missing", "short"]
)
def test_predict_validates_history(server, cut, text):
    sc = synthetic_scene("p")
    del sc.agents[2].history_xy[-cut:]
    res = server.stub.Predict(pb.PredictRequest(scenes=[sc]), timeout=10).results[0]
    assert res.status.code == INVALID and res.status.violations[0].field == "scenes[0].agents[2].history_xy"
    assert text in res.status.message


@pytest.mark.parametrize("n", [0, io_spec.MAX_SCENES_PER_REQUEST + 1], ids=["none", "too_many"])
def test_scene_count_limits_fail_the_rpc(server, n):
    scene = synthetic_scene("x", agents=1, lanes=0)
    with pytest.raises(grpc.RpcError) as e:
        server.stub.Refine(pb.RefineRequest(scenes=[scene] * n), timeout=10)
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "scenes" in e.value.details()


def test_nonfinite_output_is_internal_per_scene(make_server, nan_model_dir):
    srv = make_server(model_dir=nan_model_dir)
    before = metric("srefiner_nonfinite_outputs_total", model="refiner")
    good, bad = synthetic_scene("good"), synthetic_scene("bad", x0=5000.0)
    resp = srv.stub.Refine(pb.RefineRequest(scenes=[good, bad]), timeout=10)
    assert resp.results[0].status.code == 0
    assert resp.results[1].status.code == INTERNAL
    assert "non-finite" in resp.results[1].status.message and "test-0" in resp.results[1].status.message
    assert metric("srefiner_nonfinite_outputs_total", model="refiner") == before + 1


def test_lane_resampling_matches_model_polyline():
    from model.data.polyline import cut_and_resample as reference
    from service.codec import cut_and_resample

    rng = np.random.default_rng(3)
    lanes = [np.cumsum(rng.uniform(0.5, 9.0, (n, 2)), axis=0) for n in (2, 5, 17, 40)]
    lanes.append(np.array([[1.0, 1.0], [1.0, 1.0], [4.0, 5.0]]))  # duplicate point
    pieces, owner = cut_and_resample(np.concatenate(lanes), np.array([len(x) for x in lanes]))
    want = [reference(x, io_spec.LANE_MAX_LENGTH, io_spec.LANE_POINTS) for x in lanes]
    np.testing.assert_allclose(pieces, np.concatenate(want), atol=1e-6)
    np.testing.assert_array_equal(owner, np.repeat(np.arange(len(lanes)), [len(w) for w in want]))
    assert (np.bincount(owner) > 1).any()


def test_load_test_compares_its_latency_with_the_servers_per_scene_histogram(make_server):
    """`srefiner loadtest --metrics-url`: the server's per-scene histogram over the run (sum / count) against the
    client's mean; the server's time is part of each round trip, so it is below the client's but close."""
    import asyncio

    from tools.loadtest import build_requests, run_load, scene_latency_totals, server_agreement

    srv = make_server()
    srv.slow_down("refiner", 0.01)  # 10 ms of model time per batch, so that transport is a small share
    url = f"http://127.0.0.1:{srv.server.metrics_port}/metrics"
    requests = build_requests([synthetic_scene(f"h{i}", agents=4, seed=i) for i in range(4)], 1, count=4)
    before = scene_latency_totals(url)
    report = asyncio.run(run_load(f"127.0.0.1:{srv.port}", requests, concurrency=2, duration_s=1.0))
    agree = server_agreement(before, scene_latency_totals(url), report, 1)
    assert report["ok_requests"] > 20 and scene_latency_totals(url)[1] - before[1] == report["scenes"]
    assert 0.5 < agree["ratio"] <= 1.0, agree
