"""Smoke client for a running SRefiner server: health, real-scene Refine calls, /metrics.

Used by scripts/image_test.sh (against the container) and tests/deploy (against a local server).
Scenes are real INTERACTION recordings: the agents present in all HIST_STEPS frames ending at a present
frame, in a scene frame translated to their mean present position; the K joint modes sent to Refine are
constant-velocity extrapolations at K speed factors (metres, 0.1 s steps).

CLI: python deploy/smoke_client.py --addr 127.0.0.1:50051 --metrics-url http://127.0.0.1:9464/metrics
     [--requests N] [--scenes-per-request S]   (prints one JSON line, exits non-zero on any failure)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import urllib.request
from pathlib import Path

import grpc
import numpy as np
import pandas as pd
from grpc_health.v1 import health_pb2, health_pb2_grpc

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from model.io_spec import DT, FUT_STEPS, HIST_STEPS, NUM_MODES  # noqa: E402
from service._proto import refiner_pb2 as pb  # noqa: E402
from service.client import RefinerClient, result_arrays, scene_to_proto  # noqa: E402

RECORDING = "DR_USA_Intersection_EP0/vehicle_tracks_000.csv.gz"
SPEED_FACTORS = np.linspace(0.8, 1.2, NUM_MODES, dtype=np.float32)  # (K,)
READINESS = ("", "srefiner.v1.RefinerService")


def data_root() -> Path:
    env = os.environ.get("SREFINER_DATA_ROOT")
    return Path(env) if env else (REPO.parent / "shared" / "data" / "interaction").resolve()


def load_tracks(root: Path, recording: str = RECORDING) -> pd.DataFrame:
    return pd.read_csv(root / "recorded_trackfiles" / recording)


def real_scene(tracks: pd.DataFrame, present_frame: int, max_agents: int = 64) -> pb.Scene:
    """Scene of the agents observed in every one of the HIST_STEPS frames ending at `present_frame`."""
    window = tracks[(tracks.frame_id > present_frame - HIST_STEPS) & (tracks.frame_id <= present_frame)]
    counts = window.groupby("track_id").frame_id.count()
    ids = counts[counts == HIST_STEPS].index.to_numpy()[:max_agents]
    if len(ids) == 0:
        raise ValueError(f"no agent observed in all {HIST_STEPS} frames ending at {present_frame}")
    w = window[window.track_id.isin(ids)].sort_values(["track_id", "frame_id"])
    hist = w[["x", "y"]].to_numpy(np.float64).reshape(len(ids), HIST_STEPS, 2)  # (A, H, 2) map frame
    hist = (hist - hist[:, -1].mean(axis=0)).astype(np.float32)  # scene frame: translation only
    heading = w.psi_rad.to_numpy(np.float32).reshape(len(ids), HIST_STEPS)[:, -1]
    vel = (hist[:, -1] - hist[:, -2]) / DT  # (A, 2) m/s
    steps = (np.arange(1, FUT_STEPS + 1, dtype=np.float32) * DT)[None, None, :, None]  # (1, 1, T, 1)
    modes = hist[:, -1][:, None, None] + vel[:, None, None] * SPEED_FACTORS[None, :, None, None] * steps
    pose = np.concatenate([hist[:, -1], heading[:, None]], axis=1)  # (A, 3)
    size = w[["length", "width"]].to_numpy(np.float32)[HIST_STEPS - 1::HIST_STEPS]  # (A, 2)
    return scene_to_proto(f"{RECORDING}@{present_frame}", ids, pose, modes=modes, hist_xy=hist, size=size)


def busiest_frames(tracks: pd.DataFrame, n: int, stride: int = 10) -> list[int]:
    """The n present frames (multiples of `stride`) with the most agents, in time order."""
    per_frame = tracks[tracks.frame_id % stride == 0].groupby("frame_id").track_id.count()
    per_frame = per_frame[per_frame.index >= HIST_STEPS]
    return sorted(int(f) for f in per_frame.nlargest(n).index)


def real_request(tracks: pd.DataFrame, scenes: int) -> pb.RefineRequest:
    return pb.RefineRequest(scenes=[real_scene(tracks, f) for f in busiest_frames(tracks, scenes)])


def health(channel: grpc.Channel, service: str, timeout: float = 3.0) -> str:
    reply = health_pb2_grpc.HealthStub(channel).Check(health_pb2.HealthCheckRequest(service=service),
                                                      timeout=timeout)
    return health_pb2.HealthCheckResponse.ServingStatus.Name(reply.status)


def wait_ready(channel: grpc.Channel, timeout_s: float) -> None:
    """Poll the readiness names until SERVING or raise TimeoutError."""
    deadline = time.monotonic() + timeout_s
    last = "no answer"
    while time.monotonic() < deadline:
        try:
            if all(health(channel, s, timeout=1.0) == "SERVING" for s in READINESS):
                return
            last = "NOT_SERVING"
        except grpc.RpcError as e:
            last = e.code().name
        time.sleep(0.2)
    raise TimeoutError(f"server not SERVING after {timeout_s} s (last: {last})")


def check_refine(reply: pb.RefineResponse, request: pb.RefineRequest) -> int:
    """Assert one OK result per scene with finite (A, K, T, 2) refined modes; returns agents checked."""
    assert len(reply.results) == len(request.scenes), (len(reply.results), len(request.scenes))
    agents = 0
    for res, scene in zip(reply.results, request.scenes, strict=True):
        assert res.status.code == 0, f"{res.scene_id}: {res.status.code} {res.status.message}"
        out = result_arrays(res)
        assert out["ids"].tolist() == [a.id for a in scene.agents]
        assert out["refined"].shape == (len(scene.agents), NUM_MODES, FUT_STEPS, 2)
        assert np.isfinite(out["refined"]).all(), res.scene_id
        agents += len(scene.agents)
    assert reply.refiner.sha256, "response has no refiner sha256"
    return agents


def fetch_metrics(url: str) -> str:
    with urllib.request.urlopen(url, timeout=5) as r:  # noqa: S310 (127.0.0.1 only)
        assert r.status == 200, r.status
        return r.read().decode()


def run(addr: str, metrics_url: str | None, requests: int, scenes: int, timeout_s: float) -> dict:
    request = real_request(load_tracks(data_root()), scenes)
    with grpc.insecure_channel(addr) as channel:
        wait_ready(channel, timeout_s)
        status = {s or '""': health(channel, s) for s in (*READINESS, "liveness")}
    latencies, agents = [], 0
    with RefinerClient(addr, timeout_s=10.0) as client:
        info = client.model_info()
        for _ in range(requests):
            t0 = time.perf_counter()
            reply = client.refine(request.scenes)
            latencies.append(time.perf_counter() - t0)
            agents += check_refine(reply, request)
    out = {"health": status, "refiner": {"version": info.refiner.version, "sha256": info.refiner.sha256[:12]},
           "requests": requests, "scenes_per_request": scenes,
           "agents_per_scene": [len(s.agents) for s in request.scenes], "agents_refined": agents,
           "client_p50_ms": round(1e3 * float(np.median(latencies)), 2)}
    if metrics_url:
        text = fetch_metrics(metrics_url)
        assert "srefiner_scene_latency_seconds_bucket" in text and "srefiner_ready 1.0" in text
        out["metrics_bytes"] = len(text)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--addr", default="127.0.0.1:50051")
    parser.add_argument("--metrics-url", default=None)
    parser.add_argument("--requests", type=int, default=3)
    parser.add_argument("--scenes-per-request", type=int, default=2)
    parser.add_argument("--ready-timeout", type=float, default=60.0)
    args = parser.parse_args(argv)
    out = run(args.addr, args.metrics_url, args.requests, args.scenes_per_request, args.ready_timeout)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
