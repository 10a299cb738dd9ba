"""`srefiner loadtest`: bounded grpc.aio load against Refine, closed loop (C workers) or open loop (--rate).

Requests are serialised once up front and sent as raw bytes, so the client spends its CPU on gRPC only.
Scenes: real ones from --data-root (modes from the baseline ONNX in --model-dir), or --synthetic.
Closed-loop report: requests, scenes, errors {CODE: n} (RPC codes, and "scene:CODE" for per-scene statuses),
throughput_scenes_per_s, latency_ms {p50, p90, p99, max}, plus the settings. `--channels N` spreads the workers
over N connections (N clients; one connection is one planner): SO_REUSEPORT spreads connections, not calls.
Open loop (`--rate R`: R requests per second, Poisson or fixed arrivals, independent of the answers, so
overload is offered rather than self-limited): codes, goodput (OK scenes per second), latency of admitted
(OK) requests, latency of the server's refusals (RESOURCE_EXHAUSTED, and DEADLINE_EXCEEDED answered before
the client deadline), per-second OK/refused counts, and after the load a recovery probe (1-scene requests
every 50 ms: seconds until every later one succeeds).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import json
import math
import time
from collections import Counter
from typing import Any

import grpc
import numpy as np

from model import io_spec, paths
from service._proto import refiner_pb2 as pb
from service.client import CODE_NAMES, channel_options
from service.errors import ServerUnavailable

METHOD = "/srefiner.v1.RefinerService/Refine"
BACKOFF_S = 0.005  # closed loop: pause of a worker after RESOURCE_EXHAUSTED
READY_TIMEOUT_S = 10.0  # how long the channels may take to connect, all together, before the load test gives up
K, T = io_spec.NUM_MODES, io_spec.FUT_STEPS


def build_requests(scenes: list[pb.Scene], per_request: int, count: int = 64) -> list[bytes]:
    """`count` serialised RefineRequests of `per_request` scenes each, cycling through `scenes`."""
    cyc = itertools.cycle(scenes)
    return [pb.RefineRequest(scenes=[next(cyc) for _ in range(per_request)]).SerializeToString() for _ in range(count)]


async def _ready(chs: list[grpc.aio.Channel], target: str) -> None:
    """Wait until every channel is connected, READY_TIMEOUT_S for all of them together; else ServerUnavailable
    (one line from `srefiner`)."""
    try:
        await asyncio.wait_for(asyncio.gather(*(ch.channel_ready() for ch in chs)), READY_TIMEOUT_S)
    except TimeoutError:
        raise ServerUnavailable(f"no server ready at {target} within {READY_TIMEOUT_S:g} s (see --target)") from None


async def run_load(
    target: str,
    requests: list[bytes],
    concurrency: int,
    duration_s: float,
    timeout_s: float = 1.0,
    max_requests: int = 1_000_000,
    metadata: tuple = (),
    channels: int = 1,
) -> dict[str, Any]:
    """Closed loop: each worker sends, waits, repeats until `duration_s` or `max_requests` in total.

    `channels` > 1 opens that many channels, each its own connection (a local subchannel pool), worker w
    using channel w % channels: several clients, as the kernel's SO_REUSEPORT spreads connections, not calls."""
    latencies: list[float] = []
    errors: Counter[str] = Counter()
    scenes = 0
    sent = itertools.count()
    opts = channel_options() + ([("grpc.use_local_subchannel_pool", 1)] if channels > 1 else [])
    async with contextlib.AsyncExitStack() as stack:
        chs = [
            await stack.enter_async_context(grpc.aio.insecure_channel(target, options=opts)) for _ in range(channels)
        ]
        calls = [ch.unary_unary(METHOD) for ch in chs]  # bytes in, bytes out
        await _ready(chs, target)
        end = time.perf_counter() + duration_s

        async def worker(w: int) -> None:
            nonlocal scenes
            call = calls[w % channels]
            while time.perf_counter() < end and (i := next(sent)) < max_requests:
                body = requests[(i + w) % len(requests)]
                t0 = time.perf_counter()
                try:
                    raw = await call(body, timeout=timeout_s, metadata=metadata)
                except grpc.aio.AioRpcError as e:
                    errors[e.code().name] += 1
                    if e.code() == grpc.StatusCode.RESOURCE_EXHAUSTED:
                        await asyncio.sleep(BACKOFF_S)  # as the server asks: retry with backoff
                    continue
                latencies.append(time.perf_counter() - t0)
                for r in pb.RefineResponse.FromString(raw).results:
                    scenes += 1
                    if r.status.code:
                        errors[f"scene:{CODE_NAMES.get(r.status.code, r.status.code)}"] += 1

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
        | {"max": float(lat.max()), "mean": float(lat.mean())},
    }


def scene_latency_totals(metrics_url: str, method: str = "Refine") -> tuple[float, float]:
    """(sum of seconds, count) of the server's `srefiner_scene_latency_seconds` for `method`, all agent buckets."""
    import urllib.request

    from prometheus_client.parser import text_string_to_metric_families

    try:
        with urllib.request.urlopen(metrics_url, timeout=5) as r:  # noqa: S310 - a URL the user gives
            text = r.read().decode()
    except (OSError, ValueError) as e:  # URLError, refused, timed out; ValueError: not a URL
        raise ServerUnavailable(f"no metrics at {metrics_url}: {getattr(e, 'reason', e)}") from None
    total = count = 0.0
    for fam in text_string_to_metric_families(text):
        if fam.name != "srefiner_scene_latency_seconds":
            continue
        for sample in fam.samples:
            if sample.labels.get("method") != method:
                continue
            if sample.name.endswith("_sum"):
                total += sample.value
            elif sample.name.endswith("_count"):
                count += sample.value
    return total, count


def _all_totals(urls: list[str]) -> tuple[float, float]:
    """`scene_latency_totals` summed over several servers (one per process behind a shared port)."""
    totals = [scene_latency_totals(u) for u in urls]
    return sum(t[0] for t in totals), sum(t[1] for t in totals)


def server_agreement(
    before: tuple[float, float], after: tuple[float, float], client: dict[str, Any], scenes_per_request: int
) -> dict[str, float]:
    """The server's mean per-scene latency over the run (histogram sum / count) against the client's mean
    request latency per scene; `ratio` 1 = the two agree."""
    seconds, n = after[0] - before[0], after[1] - before[1]
    server_ms = 1e3 * seconds / n if n else float("nan")
    client_ms = client["latency_ms"]["mean"] / scenes_per_request
    return {"server_scene_mean_ms": server_ms, "client_scene_mean_ms": client_ms, "ratio": server_ms / client_ms}


def _pct(values: list[float]) -> dict[str, float]:
    arr = np.asarray(values) * 1e3 if values else np.full(1, np.nan)
    return {"n": len(values), "p50": float(np.percentile(arr, 50)), "p99": float(np.percentile(arr, 99))}


async def run_open_loop(
    target: str,
    requests: list[bytes],
    rate: float,
    duration_s: float,
    timeout_s: float = 1.0,
    poisson: bool = True,
    seed: int = 0,
    metadata: tuple = (),
    recovery_s: float = 3.0,
    max_inflight: int = 20_000,
) -> dict[str, Any]:
    """Offer `rate` requests/s for `duration_s` whatever the answers; then probe recovery."""
    rng = np.random.default_rng(seed)
    codes: Counter[str] = Counter()
    ok_lat: list[float] = []
    refused_lat: list[float] = []
    per_s: dict[int, Counter[str]] = {}
    per_s_ok_lat: dict[int, list[float]] = {}
    ok_scenes = 0
    async with grpc.aio.insecure_channel(target, options=channel_options()) as ch:
        call = ch.unary_unary(METHOD)
        await _ready([ch], target)
        t_start = time.perf_counter()

        async def one(i: int) -> None:
            nonlocal ok_scenes
            t0 = time.perf_counter()
            sec = per_s.setdefault(int(t0 - t_start), Counter())
            try:
                raw = await call(requests[i % len(requests)], timeout=timeout_s, metadata=metadata)
            except grpc.aio.AioRpcError as e:
                dt = time.perf_counter() - t0
                codes[e.code().name] += 1
                refused = e.code() == grpc.StatusCode.RESOURCE_EXHAUSTED or (
                    e.code() == grpc.StatusCode.DEADLINE_EXCEEDED and dt < 0.9 * timeout_s
                )
                if refused:
                    refused_lat.append(dt)
                sec["refused" if refused else e.code().name] += 1
                return
            ok_lat.append(time.perf_counter() - t0)
            per_s_ok_lat.setdefault(int(t0 - t_start), []).append(ok_lat[-1])
            codes["OK"] += 1
            sec["OK"] += 1
            ok_scenes += sum(1 for r in pb.RefineResponse.FromString(raw).results if r.status.code == 0)

        tasks: set[asyncio.Task[None]] = set()
        next_t, i = 0.0, 0
        late: list[float] = []  # how far behind its schedule each send was (the generator's own stalls)
        while next_t < duration_s:
            delay = t_start + next_t - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            late.append(max(0.0, time.perf_counter() - t_start - next_t))
            if len(tasks) < max_inflight:
                task = asyncio.ensure_future(one(i))
                tasks.add(task)
                task.add_done_callback(tasks.discard)
            else:
                codes["client_dropped"] += 1
            i += 1
            next_t += rng.exponential(1.0 / rate) if poisson else 1.0 / rate
        await asyncio.gather(*tasks)
        wall = time.perf_counter() - t_start
        recovery = await _recovery(call, requests[0], timeout_s, metadata, recovery_s)
    return {
        "mode": "open_loop",
        "offered_rps": rate,
        "arrivals": "poisson" if poisson else "fixed",
        "sent": i,
        "codes": dict(codes),
        "wall_s": wall,
        "goodput_scenes_per_s": ok_scenes / duration_s,
        "ok_latency_ms": _pct(ok_lat),
        "refused_latency_ms": _pct(refused_lat),
        "send_lateness_ms": _pct(late) | {"max": 1e3 * max(late, default=0.0)},
        "per_second": [
            dict(per_s.get(k, {})) | ({"ok_p99_ms": _pct(per_s_ok_lat[k])["p99"]} if k in per_s_ok_lat else {})
            for k in range(int(duration_s) + 1)
        ],
        "recovery": recovery,
    }


async def _recovery(call: Any, body: bytes, timeout_s: float, metadata: tuple, seconds: float) -> dict[str, Any]:
    """1-scene requests every 50 ms for `seconds`: when did the last failure happen (seconds after the load)."""
    t0, last_fail, n, ok = time.perf_counter(), None, 0, 0
    while time.perf_counter() - t0 < seconds:
        t = time.perf_counter()
        try:
            await call(body, timeout=timeout_s, metadata=metadata)
            ok += 1
        except grpc.aio.AioRpcError:
            last_fail = time.perf_counter() - t0
        n += 1
        await asyncio.sleep(max(0.0, 0.05 - (time.perf_counter() - t)))
    return {"probes": n, "ok": ok, "recovered_after_s": 0.0 if last_fail is None else round(last_fail, 3)}


def _scenes(args: argparse.Namespace) -> list[pb.Scene]:
    if args.synthetic:
        from service.client import scene_to_proto

        rng = np.random.default_rng(0)
        out = []
        for i in range(32):
            a = int(rng.integers(4, 20))
            pose = np.concatenate([rng.uniform(-30, 30, (a, 2)), rng.uniform(-3, 3, (a, 1))], 1).astype(np.float32)
            modes = (pose[:, None, None, :2] + rng.normal(0, 3, (a, K, T, 2))).astype(np.float32)
            lanes = rng.uniform(-40, 40, (40, io_spec.LANE_POINTS, 2)).cumsum(1).astype(np.float32) * 0.2
            out.append(scene_to_proto(f"syn{i}", np.arange(a), pose, modes, lanes=lanes))
        return out
    from tools.client_cli import baseline_modes, load_scenes, to_protos

    scenes = load_scenes(args.data_root, args.recording, args.num_scenes, args.cache_dir)
    modes, _ = baseline_modes(scenes, args.model_dir)
    return to_protos(scenes, modes)


def _check(args: argparse.Namespace) -> None:
    """Settings that only make sense together: one line, as `srefiner`'s other errors."""
    if args.rate and args.channels is not None:
        raise SystemExit("srefiner loadtest: --channels is for the closed loop; --rate uses one connection")
    if args.channels is not None and args.channels > args.concurrency:
        raise SystemExit(
            f"srefiner loadtest: --channels {args.channels} exceeds --concurrency {args.concurrency} "
            "(a connection without a worker carries no calls)"
        )


def run(args: argparse.Namespace) -> int:
    from service.client import read_token, token_metadata

    _check(args)
    channels = args.channels or 1
    scenes = _scenes(args)
    requests = build_requests(scenes, args.scenes_per_request)
    metadata = token_metadata(read_token(args.token_file))
    if args.rate:
        report = asyncio.run(
            run_open_loop(
                args.target,
                requests,
                args.rate,
                args.duration,
                args.timeout_s,
                args.arrivals == "poisson",
                metadata=metadata,
            )
        )
    else:
        before = _all_totals(args.metrics_url) if args.metrics_url else None
        report = asyncio.run(
            run_load(
                args.target,
                requests,
                args.concurrency,
                args.duration,
                args.timeout_s,
                metadata=metadata,
                channels=channels,
            )
        )
        if before is not None:
            try:  # a server gone during the load must not cost the report
                after = _all_totals(args.metrics_url)
                report["server_histogram"] = server_agreement(before, after, report, args.scenes_per_request)
            except ServerUnavailable as e:
                report["server_histogram"] = {"error": str(e)}
    report |= {
        "target": args.target,
        "concurrency": None if args.rate else args.concurrency,
        "channels": None if args.rate else channels,
        "duration_s": args.duration,
        "scenes_per_request": args.scenes_per_request,
        "source": "synthetic" if args.synthetic else f"{scenes[0].scene_id.split('#')[0]} ({len(scenes)} scenes)",
        "mean_agents_per_scene": float(np.mean([len(s.agents) for s in scenes])),
    }
    text = json.dumps(report, indent=2)
    if args.report:
        with open(args.report, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


def _at_least_one(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):  # NaN fails the first, inf the second
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("loadtest", help="bounded closed-loop gRPC load against a server")
    p.add_argument("--target", default="127.0.0.1:50051")
    p.add_argument("--data-root", help="INTERACTION root (default $SREFINER_DATA_ROOT or ../shared/data/interaction)")
    p.add_argument("--recording", help="default: the first validation recording under --data-root, else its first")
    p.add_argument("--cache-dir", default=str(paths.SCENE_CACHE))
    p.add_argument("--num-scenes", type=_at_least_one, default=64, help="distinct real scenes to cycle through")
    p.add_argument("--model-dir", default=str(paths.ARTIFACTS), help="baseline ONNX producing the input modes")
    p.add_argument("--synthetic", action="store_true", help="synthetic scenes instead of real ones")
    p.add_argument("--concurrency", type=_at_least_one, default=8)
    p.add_argument(
        "--channels",
        type=_at_least_one,
        help="closed loop: connections the workers take in turn, at most --concurrency (several clients; "
        "default 1, one planner)",
    )
    p.add_argument("--duration", type=_positive, default=10.0, help="seconds (bounded)")
    p.add_argument("--scenes-per-request", type=_at_least_one, default=1)
    p.add_argument("--timeout-s", type=_positive, default=1.0, help="per-RPC deadline")
    p.add_argument("--rate", type=_positive, help="open loop: offered requests per second (else closed loop)")
    p.add_argument("--arrivals", choices=("poisson", "fixed"), default="poisson", help="open-loop arrivals")
    p.add_argument("--token-file", help="file holding the bearer token to send")
    p.add_argument(
        "--metrics-url",
        action="append",
        help="the server's /metrics (e.g. http://127.0.0.1:9464/metrics): compare "
        "its per-scene latency histogram with the client's figure (closed loop); repeat it for every process "
        "of a server shared by several (--reuse-port), so that all of their scenes count",
    )
    p.add_argument("--report", help="write the JSON report here")
    p.set_defaults(func=run)
