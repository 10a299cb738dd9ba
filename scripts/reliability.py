#!/usr/bin/env python3
"""Reliability measurements of a real `srefiner serve` on 127.0.0.1 (the README's reliability section).

Starts the server (shipped models, 1 inference worker) pinned to one core, drives it from this process pinned to
the other, and writes one JSON report per step under --out:
  maximal.json   the largest legal request (1,024 agents, 262,144 agent x lane pairs): its time (the bound),
                 then 1-scene requests with a 1 s deadline right after it (the lock-out sequence);
  capacity.json  closed-loop capacity (1-scene requests, concurrency 4, 5 ms backoff after RESOURCE_EXHAUSTED)
                 on real held-out scenes;
  unloaded.json  open loop at 0.3x capacity (the unloaded latency);
  overload.json  open loop at 2x capacity, 1 s deadlines, then the recovery probe;
  fuzz.json      `srefiner fuzz` (10,000 malformed requests by default);
  soak.json      open loop at 0.5x capacity for --soak-s seconds, server RSS sampled every 10 s.

    .venv/bin/python scripts/reliability.py --out artifacts/reliability [--soak-s 1800] [--skip soak]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import grpc
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model import io_spec  # noqa: E402
from service._proto import refiner_pb2 as pb  # noqa: E402
from service.client import channel_options, scene_to_proto  # noqa: E402
from tools.fuzz import run_fuzz  # noqa: E402
from tools.loadtest import build_requests, run_load, run_open_loop  # noqa: E402

RECORDING = "DR_USA_Roundabout_FT/vehicle_tracks_008"  # a validation recording (model/data/split.py)


def start_server(cpu: int | None, workers: int = 1) -> tuple[subprocess.Popen, int, int]:
    """`srefiner serve` (shipped models) pinned to `cpu` (None: not pinned) with `workers` inference workers;
    returns (process, gRPC port, metrics port) once it is ready."""
    pin = ["taskset", "-c", str(cpu)] if cpu is not None else []
    cmd = [
        *pin,
        str(ROOT / ".venv/bin/srefiner"),
        "serve",
        "--port",
        "0",
        "--metrics-port",
        "0",
        "--inference-workers",
        str(workers),
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    port = metrics = None
    for line in proc.stdout:  # type: ignore[union-attr]
        if m := re.search(r"listening on 127\.0\.0\.1:(\d+) \(metrics (\d+)\)", line):
            port, metrics = int(m.group(1)), int(m.group(2))
        if "ready" in line and port and metrics:
            return proc, port, metrics
    raise SystemExit("server did not start")


def rejections(metrics_port: int) -> dict[str, float]:
    """The server's srefiner_rejections_total by reason so far (non-zero ones)."""
    import urllib.request

    text = urllib.request.urlopen(f"http://127.0.0.1:{metrics_port}/metrics", timeout=5).read().decode()
    found = re.findall(r'^srefiner_rejections_total\{reason="(\w+)"\} (\S+)$', text, re.M)
    return {k: float(v) for k, v in found if float(v)}


def rss_mb(pid: int) -> float:
    text = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmRSS:\s+(\d+)", text).group(1)) / 1024  # type: ignore[union-attr]


def real_requests(data_root: str | None, n: int) -> list[bytes]:
    from tools.client_cli import baseline_modes, load_scenes, to_protos

    scenes = load_scenes(data_root, RECORDING, n, str(ROOT / ".cache/scenes"))
    modes, _ = baseline_modes(scenes, str(ROOT / "artifacts"))
    return build_requests(to_protos(scenes, modes), 1, count=n)


def maximal_request() -> pb.RefineRequest:
    """8 scenes x 128 agents x 256 one-piece lanes = the per-request agent and agent x lane limits exactly."""
    rng = np.random.default_rng(0)
    scenes_n = io_spec.MAX_AGENTS_PER_REQUEST // io_spec.MAX_AGENTS
    lanes_n = io_spec.MAX_AGENT_LANE_PAIRS_PER_REQUEST // io_spec.MAX_AGENTS_PER_REQUEST
    out = []
    for s in range(scenes_n):
        a = io_spec.MAX_AGENTS
        pose = np.concatenate([rng.uniform(-60, 60, (a, 2)), rng.uniform(-3, 3, (a, 1))], 1).astype(np.float32)
        steps = np.arange(1, io_spec.FUT_STEPS + 1, dtype=np.float32)[None, None, :, None]
        heading = np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], -1)[:, None, None, :]
        modes = pose[:, None, None, :2] + steps * heading * np.linspace(0.6, 1.4, 6)[None, :, None, None]
        back = np.arange(io_spec.HIST_STEPS - 1, -1, -1, dtype=np.float32)[None, :, None]
        hist = (pose[:, None, :2] - back * heading[:, 0]).astype(np.float32)
        start = rng.uniform(-60, 60, (lanes_n, 1, 2))
        lanes = (start + np.array([[0.0, 0.0], [19.0, 0.0]])[None]).astype(np.float32)
        out.append(scene_to_proto(f"max{s}", np.arange(a), pose, modes.astype(np.float32), hist, lanes=lanes))
    return pb.RefineRequest(scenes=out)


def step_maximal(port: int) -> dict:
    ch = grpc.insecure_channel(f"127.0.0.1:{port}", channel_options())
    refine = ch.unary_unary("/srefiner.v1.RefinerService/Refine")
    request = maximal_request()
    big = request.SerializeToString()
    small = pb.RefineRequest(scenes=[request.scenes[0]])  # a copy: 8 agents, 16 lanes of the first scene
    del small.scenes[0].agents[8:]
    del small.scenes[0].lanes[16:]
    small_b = small.SerializeToString()
    t0 = time.monotonic()
    pb.PredictResponse.FromString(ch.unary_unary("/srefiner.v1.RefinerService/Predict")(big, timeout=300))
    predict_s = time.monotonic() - t0
    t0 = time.monotonic()
    res = pb.RefineResponse.FromString(refine(big, timeout=300))
    big_s = time.monotonic() - t0
    after = []
    t1 = time.monotonic()
    for _ in range(20):
        t = time.monotonic()
        try:
            refine(small_b, timeout=1.0)
            after.append({"ok": True, "at_s": round(t - t1, 4), "ms": round((time.monotonic() - t) * 1e3, 2)})
        except grpc.RpcError as e:
            after.append({"ok": False, "at_s": round(t - t1, 4), "code": e.code().name})
    first_ok = next((a["at_s"] for a in after if a["ok"]), None)
    ch.close()
    return {
        "maximal_request": {
            "scenes": len(res.results),
            "agents": io_spec.MAX_AGENTS_PER_REQUEST,
            "agent_lane_pairs": io_spec.MAX_AGENT_LANE_PAIRS_PER_REQUEST,
            "ok_scenes": sum(r.status.code == 0 for r in res.results),
            "seconds": round(big_s, 3),
            "predict_seconds": round(predict_s, 3),
            "bytes": len(big),
        },
        "after": after,
        "first_ok_after_s": first_ok,
        "all_ok": all(a["ok"] for a in after),
    }


def _delta(after: dict[str, float], before: dict[str, float]) -> dict[str, float]:
    return {k: v - before.get(k, 0.0) for k, v in after.items() if v - before.get(k, 0.0)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=ROOT / "artifacts" / "reliability")
    p.add_argument("--data-root")
    p.add_argument("--server-cpu", type=int, default=1)
    p.add_argument("--client-cpu", type=int, default=0)
    p.add_argument("--overload-s", type=float, default=60.0)
    p.add_argument("--soak-s", type=float, default=1800.0)
    p.add_argument("--fuzz", type=int, default=10_000)
    p.add_argument("--skip", nargs="*", default=[], choices=("maximal", "overload", "fuzz", "soak"))
    args = p.parse_args()
    os.sched_setaffinity(0, {args.client_cpu})
    args.out.mkdir(parents=True, exist_ok=True)
    proc, port, metrics_port = start_server(args.server_cpu)
    target = f"127.0.0.1:{port}"
    write = lambda name, obj: (args.out / name).write_text(json.dumps(obj, indent=2) + "\n")  # noqa: E731
    try:
        if "maximal" not in args.skip:
            write("maximal.json", step_maximal(port) | {"server_rss_mb": rss_mb(proc.pid)})
        reqs = real_requests(args.data_root, 64)
        if not {"overload", "soak"} <= set(args.skip):  # both need the capacity of this run
            cap = asyncio.run(run_load(target, reqs, 4, 20.0, 1.0))
            ok = cap["scenes"] - sum(v for k, v in cap["errors"].items() if k.startswith("scene:"))
            capacity = ok / cap["wall_s"]
            write("capacity.json", cap | {"recording": RECORDING})
        if "overload" not in args.skip:
            unloaded = asyncio.run(run_open_loop(target, reqs, 0.3 * capacity, 20.0, 1.0))
            write("unloaded.json", unloaded)
            before = rejections(metrics_port)
            over = asyncio.run(run_open_loop(target, reqs, 2.0 * capacity, args.overload_s, 1.0))
            over["server_rejections"] = _delta(rejections(metrics_port), before)
            summary = {
                "capacity_scenes_per_s": capacity,
                "goodput_over_capacity": over["goodput_scenes_per_s"] / capacity,
                "refused_p50_ms": over["refused_latency_ms"]["p50"],
                "admitted_p99_ms": over["ok_latency_ms"]["p99"],
                "unloaded_p99_ms": unloaded["ok_latency_ms"]["p99"],
                "admitted_p99_over_unloaded_p99": over["ok_latency_ms"]["p99"] / unloaded["ok_latency_ms"]["p99"],
                "recovered_after_s": over["recovery"]["recovered_after_s"],
            }
            write("overload.json", over | {"summary": summary})
        if "fuzz" not in args.skip:
            with grpc.insecure_channel(target, channel_options()) as ch:
                write("fuzz.json", run_fuzz(ch, args.fuzz, seed=0) | {"server_alive": proc.poll() is None})
        if "soak" not in args.skip:
            samples: list[tuple[float, float]] = []

            async def sample() -> None:
                t0 = time.monotonic()
                while time.monotonic() - t0 < args.soak_s + 5:
                    samples.append((round(time.monotonic() - t0, 1), rss_mb(proc.pid)))
                    await asyncio.sleep(10.0)

            async def soak() -> dict:
                task = asyncio.ensure_future(sample())
                r = await run_open_loop(target, reqs, 0.5 * capacity, args.soak_s, 1.0)
                task.cancel()
                return r

            before = rejections(metrics_port)
            r = asyncio.run(soak())
            r["server_rejections"] = _delta(rejections(metrics_port), before)
            r["seconds_with_refusals"] = [i for i, sec in enumerate(r.pop("per_second")) if sec.get("refused")]
            base = next(m for t, m in samples if t >= 30) if any(t >= 30 for t, _ in samples) else samples[0][1]
            errors = {k: v for k, v in r["codes"].items() if k != "OK"}
            write(
                "soak.json",
                r
                | {
                    "rss_mb": samples,
                    "rss_after_30s_mb": base,
                    "rss_end_mb": samples[-1][1],
                    "rss_growth_pct": 100 * (samples[-1][1] - base) / base,
                    "errors": errors,
                },
            )
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
