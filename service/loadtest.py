"""`srefiner loadtest`: a bounded grpc.aio closed loop (C workers, fixed duration) against Refine.

Requests are serialised once up front and sent as raw bytes, so the client spends its CPU on gRPC only.
Scenes: real ones from --data-root (modes from the baseline ONNX in --model-dir), or --synthetic.
Report JSON: requests, scenes, errors {CODE: n} (RPC codes, and "scene:CODE" for per-scene statuses),
throughput_scenes_per_s, latency_ms {p50, p90, p99, max}, plus the settings.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import time
from collections import Counter
from typing import Any

import grpc
import numpy as np

from service._proto import refiner_pb2 as pb
from service.client import channel_options

METHOD = "/srefiner.v1.RefinerService/Refine"
_CODE_NAMES = {c.value[0]: c.name for c in grpc.StatusCode}


def build_requests(scenes: list[pb.Scene], per_request: int, count: int = 64) -> list[bytes]:
    """`count` serialised RefineRequests of `per_request` scenes each, cycling through `scenes`."""
    cyc = itertools.cycle(scenes)
    return [
        pb.RefineRequest(scenes=[next(cyc) for _ in range(per_request)]).SerializeToString()
        for _ in range(count)
    ]


async def run_load(
    target: str,
    requests: list[bytes],
    concurrency: int,
    duration_s: float,
    timeout_s: float = 1.0,
    max_requests: int = 1_000_000,
) -> dict[str, Any]:
    """Closed loop: each worker sends, waits, repeats until `duration_s` or `max_requests` in total."""
    latencies: list[float] = []
    errors: Counter[str] = Counter()
    scenes = 0
    sent = itertools.count()
    async with grpc.aio.insecure_channel(target, options=channel_options()) as ch:
        call = ch.unary_unary(METHOD)  # bytes in, bytes out
        await ch.channel_ready()
        end = time.perf_counter() + duration_s

        async def worker(w: int) -> None:
            nonlocal scenes
            while time.perf_counter() < end and (i := next(sent)) < max_requests:
                body = requests[(i + w) % len(requests)]
                t0 = time.perf_counter()
                try:
                    raw = await call(body, timeout=timeout_s)
                except grpc.aio.AioRpcError as e:
                    errors[e.code().name] += 1
                    continue
                latencies.append(time.perf_counter() - t0)
                for r in pb.RefineResponse.FromString(raw).results:
                    scenes += 1
                    if r.status.code:
                        errors[f"scene:{_CODE_NAMES.get(r.status.code, r.status.code)}"] += 1

        t_start = time.perf_counter()
        await asyncio.gather(*(worker(w) for w in range(concurrency)))
        wall = time.perf_counter() - t_start
    lat = np.asarray(latencies) * 1e3 if latencies else np.zeros(1)
    return {
        "requests": len(latencies) + sum(v for k, v in errors.items() if not k.startswith("scene:")),
        "ok_requests": len(latencies),
        "scenes": scenes,
        "errors": dict(errors),
        "wall_s": wall,
        "throughput_scenes_per_s": scenes / wall,
        "latency_ms": {q: float(np.percentile(lat, p)) for q, p in (("p50", 50), ("p90", 90), ("p99", 99))}
        | {"max": float(lat.max())},
    }


def _scenes(args: argparse.Namespace) -> list[pb.Scene]:
    if args.synthetic:
        from service.client import scene_to_proto

        rng = np.random.default_rng(0)
        out = []
        for i in range(32):
            a = int(rng.integers(4, 20))
            pose = np.concatenate([rng.uniform(-30, 30, (a, 2)), rng.uniform(-3, 3, (a, 1))], 1).astype(
                np.float32
            )
            modes = (pose[:, None, None, :2] + rng.normal(0, 3, (a, 6, 30, 2))).astype(np.float32)
            lanes = rng.uniform(-40, 40, (40, 10, 2)).cumsum(1).astype(np.float32) * 0.2
            out.append(scene_to_proto(f"syn{i}", np.arange(a), pose, modes, lanes=lanes))
        return out
    from service.client_cli import baseline_modes, load_scenes, to_protos

    scenes = load_scenes(args.data_root, args.recording, args.num_scenes, args.cache_dir)
    modes, _ = baseline_modes(scenes, args.model_dir)
    return to_protos(scenes, modes)


def run(args: argparse.Namespace) -> int:
    scenes = _scenes(args)
    requests = build_requests(scenes, args.scenes_per_request)
    report = asyncio.run(run_load(args.target, requests, args.concurrency, args.duration, args.timeout_s))
    report |= {
        "target": args.target,
        "concurrency": args.concurrency,
        "duration_s": args.duration,
        "scenes_per_request": args.scenes_per_request,
        "source": "synthetic" if args.synthetic else f"{args.recording} ({len(scenes)} scenes)",
        "mean_agents_per_scene": float(np.mean([len(s.agents) for s in scenes])),
    }
    text = json.dumps(report, indent=2)
    if args.report:
        with open(args.report, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("loadtest", help="bounded closed-loop gRPC load against a server")
    p.add_argument("--target", default="127.0.0.1:50051")
    p.add_argument(
        "--data-root", help="INTERACTION root (default $SREFINER_DATA_ROOT or ../shared/data/interaction)"
    )
    p.add_argument("--recording", default="DR_USA_Intersection_EP0/vehicle_tracks_000")
    p.add_argument("--cache-dir", default=".cache/scenes")
    p.add_argument("--num-scenes", type=int, default=64, help="distinct real scenes to cycle through")
    p.add_argument("--model-dir", default="artifacts", help="baseline ONNX producing the input modes")
    p.add_argument("--synthetic", action="store_true", help="synthetic scenes instead of real ones")
    p.add_argument("--concurrency", type=int, default=8)
    p.add_argument("--duration", type=float, default=10.0, help="seconds (bounded)")
    p.add_argument("--scenes-per-request", type=int, default=1)
    p.add_argument("--timeout-s", type=float, default=1.0, help="per-RPC deadline")
    p.add_argument("--report", help="write the JSON report here")
    p.set_defaults(func=run)
