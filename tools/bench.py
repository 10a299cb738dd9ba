"""`srefiner bench`: in-process refiner latency, eager torch vs onnxruntime, on real scenes.

Per-scene latency (B=1) at 8, 10, 16, 32, 64 agents, and batched throughput (B scenes per run). Scenes are real
INTERACTION windows (model.data); a scene with fewer agents than wanted gets copies of its own agents
shifted by 200 m (outside every neighbourhood radius), one with more is cut to the nearest agents.
Input modes come from the shipped baseline ONNX. Both runtimes use one thread.

Ratios measured in the same process, so that they survive machine-to-machine noise: this graph vs earlier ones
(`--previous`, `--also-previous`, at every agent count), a batch of 8 real scenes of similar size vs the same
scenes one at a time, Predict (baseline + refiner) at 10 agents, the baseline's graph vs an earlier one
(`--previous-baseline`, at every agent count), and the graph's MatMul throughput against `torch.matmul` of the same
shapes.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from model import io_spec, paths

AGENT_COUNTS = (8, 10, 16, 32, 64)
TYPICAL_AGENTS = 10  # the "10-agent scene"
BATCH_OF = 8
LANE_COUNTS = (64, 128, 256, 512, 1024)
SHIFT_M = 200.0


def resize_agents(feeds: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """Refiner feeds (B=1) with exactly n agents: cut, or tile with copies shifted by SHIFT_M."""
    a = feeds["pose"].shape[1]
    reps = -(-n // a)
    out = dict(feeds)
    for k in ("modes", "hist_xy", "hist_mask", "pose", "agent_mask"):
        out[k] = np.concatenate([feeds[k]] * reps, axis=1)[:, :n].copy()
    shift = (np.arange(reps * a)[:n] // a).astype(np.float32) * SHIFT_M
    out["pose"][0, :, 0] += shift
    out["modes"][0, :, ..., 0] += shift[:, None, None]
    out["hist_xy"][0, :, :, 0] += shift[:, None]
    return out


def resize_lanes(feeds: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """Refiner feeds (B=1) with exactly n lanes: cut, or tile with copies shifted SHIFT_M * 10 away (a bigger map
    whose extra lanes are never near an agent: the cost should stay flat)."""
    m = feeds["lanes"].shape[1]
    reps = -(-n // m)
    out = dict(feeds)
    for k in ("lanes", "lane_attr", "lane_mask"):
        out[k] = np.concatenate([feeds[k]] * reps, axis=1)[:, :n].copy()
    shift = (np.arange(reps * m)[:n] // m).astype(np.float32) * SHIFT_M * 10
    out["lanes"][0, :, :, 0] += shift[:, None]
    return out


def _timeit(fn: Callable[[], Any], iters: int) -> dict[str, float]:
    fn()
    times = []
    for _ in range(iters):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    ms = np.asarray(times) * 1e3
    return {
        "p50_ms": float(np.percentile(ms, 50)),
        "p90_ms": float(np.percentile(ms, 90)),
        "mean_ms": float(ms.mean()),
    }


def refiner_feeds(scenes: list[Any], model_dir: str) -> list[dict[str, np.ndarray]]:
    from model.data.scene import collate
    from tools.client_cli import baseline_modes

    modes, _ = baseline_modes(scenes, model_dir)
    return [
        io_spec.REFINER_CONTRACT.feeds(collate([s]).as_dict(), modes=m[None])
        for s, m in zip(scenes, modes, strict=True)
    ]


def session(path: str | Path, profile_prefix: str = "") -> Any:
    """One-thread onnxruntime CPU session (profiling to `profile_prefix`* when given)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    if profile_prefix:
        opts.enable_profiling = True
        opts.profile_file_prefix = profile_prefix
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def run(args: argparse.Namespace) -> int:
    from tools.client_cli import load_scenes

    if args.previous_baseline and not Path(args.previous_baseline).is_file():
        raise SystemExit(f"--previous-baseline {args.previous_baseline}: no such file")
    scenes = load_scenes(args.data_root, args.recording, args.scenes, args.cache_dir)
    feeds = refiner_feeds(scenes, args.model_dir)
    sess = session(Path(args.model_dir) / "refiner.onnx")
    names = [i.name for i in sess.get_inputs()]  # the model's own inputs: earlier refiners (no history) too
    module = None
    if args.refiner_ckpt:
        import torch

        from model.refiner.network import build_from_checkpoint

        torch.set_num_threads(1)
        module, _ = build_from_checkpoint(args.refiner_ckpt)
    report: dict[str, Any] = {"scenes": len(scenes), "recording": args.recording, "per_scene": {}}
    for n in AGENT_COUNTS:
        f = resize_agents(feeds[0], n)
        row = {"onnxruntime": _timeit(lambda f=f: sess.run(None, {k: f[k] for k in names}), args.iters)}
        if module is not None:
            import torch

            tf = [torch.from_numpy(f[k]) for k in names]
            with torch.inference_mode():
                row["torch_eager"] = _timeit(lambda tf=tf: module(*tf), args.iters)
            row["speedup_p50"] = row["torch_eager"]["p50_ms"] / row["onnxruntime"]["p50_ms"]
        report["per_scene"][str(n)] = row
    report["per_lane_count"] = {}
    for n in LANE_COUNTS:  # 16 agents, growing map
        f = resize_lanes(resize_agents(feeds[0], 16), n)
        report["per_lane_count"][str(n)] = _timeit(lambda f=f: sess.run(None, {k: f[k] for k in names}), args.iters)
    report["batched"] = _batched(sess, names, feeds, args.batch, args.iters)
    typical = resize_agents(feeds[0], TYPICAL_AGENTS)
    previous = [str(p) for p in [args.previous, *args.also_previous] if p and Path(p).is_file()]
    by_agents = {p: by_agent_count(sess, session(p), feeds[0], args.iters) for p in previous}
    report["vs_previous_by_agents"] = by_agents
    if previous:  # the first one at 10 agents, as before
        report["vs_previous"] = {**by_agents[previous[0]][str(TYPICAL_AGENTS)], "previous": previous[0]}
    report["batch_of_8"] = batch_vs_single(sess, names, feeds, BATCH_OF, args.iters)
    baseline = session(Path(args.model_dir) / "baseline.onnx")
    report["predict"] = predict_latency(baseline, sess, typical, args.iters)
    if args.previous_baseline:  # the baseline's graph against an earlier export, at every agent count
        other = session(args.previous_baseline)
        report["baseline_vs_previous_by_agents"] = {
            args.previous_baseline: by_agent_count(baseline, other, feeds[0], args.iters)
        }
    report["matmul"] = matmul_efficiency(Path(args.model_dir) / "refiner.onnx", typical)
    text = json.dumps(report, indent=2)
    if args.report:
        Path(args.report).write_text(text + "\n")
    print(text)
    return 0


def _batched(sess: Any, names: list[str], feeds: list[dict[str, np.ndarray]], b: int, iters: int) -> dict:
    batch = _pad_batch(feeds[:b], names)
    t = _timeit(lambda: sess.run(None, batch), max(3, iters // 5))
    return {"scenes_per_run": len(feeds[:b]), **t, "scenes_per_s": len(feeds[:b]) / (t["mean_ms"] / 1e3)}


def _feed(sess: Any, f: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {i.name: f[i.name] for i in sess.get_inputs()}


COMPARE_BLOCKS = 10  # compare_graphs: at most this many blocks per graph
MIN_PER_BLOCK = 10  # timed runs per block, at least (fewer blocks for small --iters)


def by_agent_count(current: Any, previous: Any, f: dict[str, np.ndarray], iters: int) -> dict[str, dict[str, float]]:
    """`compare_graphs` of two graphs on scene `f` resized to each of AGENT_COUNTS, keyed by the count."""
    return {str(n): compare_graphs(current, previous, resize_agents(f, n), iters) for n in AGENT_COUNTS}


def compare_graphs(current: Any, previous: Any, f: dict[str, np.ndarray], iters: int) -> dict[str, float]:
    """p50 (ms) of two graphs of one model (two refiners or two baselines) on the same scene, `iters` timed runs
    each, in blocks of runs of one graph with the graphs taking turns: both see the same machine, and each runs as
    a serving worker runs it, again and again with its own weights and buffers in the cache (alternating run by run
    makes every run start from the other graph's, which hides differences of a few per cent). Every block starts
    with one untimed run, and the graph that goes first alternates between blocks."""
    pairs = [(current, _feed(current, f)), (previous, _feed(previous, f))]
    blocks = max(1, min(COMPARE_BLOCKS, iters // MIN_PER_BLOCK))
    sizes = [iters // blocks + (1 if b < iters % blocks else 0) for b in range(blocks)]
    times: list[list[float]] = [[], []]
    for b, size in enumerate(sizes):
        for g in (0, 1) if b % 2 == 0 else (1, 0):
            sess, feed = pairs[g]
            sess.run(None, feed)
            for _ in range(size):
                t0 = time.perf_counter()
                sess.run(None, feed)
                times[g].append(time.perf_counter() - t0)
    cur, prev = (1e3 * float(np.median(t)) for t in times)
    return {"agents": int(f["pose"].shape[1]), "current_p50_ms": cur, "previous_p50_ms": prev, "ratio": cur / prev}


def _pad_batch(feeds: list[dict[str, np.ndarray]], names: list[str]) -> dict[str, np.ndarray]:
    a = max(f["pose"].shape[1] for f in feeds)
    lanes = max(f["lanes"].shape[1] for f in feeds)
    out = {}
    for k in names:
        width = lanes if k.startswith("lane") else a
        out[k] = np.stack([np.pad(f[k][0], [(0, width - f[k].shape[1])] + [(0, 0)] * (f[k].ndim - 2)) for f in feeds])
    return out


def similar_scenes(feeds: list[dict[str, np.ndarray]], n: int) -> list[dict[str, np.ndarray]]:
    """The n real scenes closest in (agents, lanes), the kind of group the server's batcher forms."""
    order = sorted(range(len(feeds)), key=lambda i: (feeds[i]["pose"].shape[1], feeds[i]["lanes"].shape[1]))
    if len(order) <= n:
        return [feeds[i] for i in order]

    def padding(start: int) -> int:
        group = [feeds[i] for i in order[start : start + n]]
        a = max(f["pose"].shape[1] for f in group)
        lanes = max(f["lanes"].shape[1] for f in group)
        return sum((a - f["pose"].shape[1]) * 100 + lanes - f["lanes"].shape[1] for f in group)

    best = min(range(len(order) - n + 1), key=padding)
    return [feeds[i] for i in order[best : best + n]]


def batch_vs_single(sess: Any, names: list[str], feeds: list[dict[str, np.ndarray]], n: int, iters: int) -> dict:
    """Per-scene cost of n similar real scenes in one padded run vs the same scenes run one at a time."""
    group = similar_scenes(feeds, n)
    batch = _pad_batch(group, names)
    single = [{k: f[k] for k in names} for f in group]
    reps = max(3, iters // 5)
    tb = _timeit(lambda: sess.run(None, batch), reps)["p50_ms"] / len(group)
    ts = _timeit(lambda: [sess.run(None, f) for f in single], reps)["p50_ms"] / len(group)
    return {
        "scenes": len(group),
        "agents": [int(f["pose"].shape[1]) for f in group],
        "lanes": [int(f["lanes"].shape[1]) for f in group],
        "batched_ms_per_scene": tb,
        "single_ms_per_scene": ts,
        "ratio": tb / ts,
    }


def predict_latency(baseline: Any, refiner: Any, f: dict[str, np.ndarray], iters: int) -> dict[str, float]:
    """Predict's model time on one scene: the baseline's modes, then the refiner on them."""
    bfeed = _feed(baseline, f)

    def predict() -> None:
        modes = baseline.run(None, bfeed)[0]
        refiner.run(None, _feed(refiner, {**f, "modes": modes}))

    t = _timeit(predict, iters)
    return {"agents": int(f["pose"].shape[1]), **t}


def matmul_efficiency(path: Path, f: dict[str, np.ndarray]) -> dict[str, Any]:
    """GFLOP/s of the graph's MatMul kernels (onnxruntime profiler) vs `torch.matmul` of the same shapes, 1 thread."""
    import os
    import tempfile

    try:
        import torch
    except ImportError:
        return {"skipped": "torch is not installed (the peak is a torch.matmul of the same shapes)"}
    with tempfile.TemporaryDirectory() as tmp:
        sess = session(path, profile_prefix=os.path.join(tmp, "prof"))
        feed = _feed(sess, f)
        for _ in range(3):
            sess.run(None, feed)
        events = json.loads(Path(sess.end_profiling()).read_text())
    kernels = [e for e in events if e.get("cat") == "Node" and e["args"].get("op_name") == "MatMul"]
    kernels = kernels[-len(kernels) // 3 :]  # the last of the three runs
    shapes, flops, us = [], 0.0, 0.0
    for e in kernels:
        ins = [next(iter(d.values())) for d in e["args"]["input_type_shape"]]
        out = next(iter(e["args"]["output_type_shape"][0].values()))
        a = ins[0]
        b = ins[1] if len(ins) > 1 else [a[-1], out[-1]]  # a weight (initializer) is not listed
        shapes.append((a, b))
        flops += 2.0 * float(np.prod(out)) * a[-1]
        us += e["dur"]
    torch.set_num_threads(1)
    mats = [(torch.randn(*a), torch.randn(*b)) for a, b in shapes]
    t = _timeit(lambda: [torch.matmul(x, y) for x, y in mats], 20)["p50_ms"]
    peak = flops / (t * 1e-3) / 1e9
    onnx = flops / (us * 1e-6) / 1e9 if us else float("nan")
    return {
        "matmuls": len(shapes),
        "mflop": flops / 1e6,
        "onnxruntime_gflops": onnx,
        "torch_gflops": peak,
        "fraction_of_torch": onnx / peak,
    }


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="in-process refiner latency: eager torch vs onnxruntime")
    p.add_argument("--model-dir", default=str(paths.ARTIFACTS), help="refiner.onnx and baseline.onnx (input modes)")
    p.add_argument("--refiner-ckpt", help="checkpoint for the eager torch numbers (needs torch)")
    p.add_argument("--data-root", help="INTERACTION root (default $SREFINER_DATA_ROOT)")
    p.add_argument(
        "--recording",
        default="DR_USA_Intersection_EP0/vehicle_tracks_000",
        help="the scene tiled to each agent count (the README's bench figures use this default)",
    )
    p.add_argument("--cache-dir", default=str(paths.SCENE_CACHE))
    p.add_argument("--scenes", type=int, default=32)
    p.add_argument("--batch", type=int, default=32, help="scenes per batched run")
    p.add_argument("--iters", type=int, default=100)
    p.add_argument(
        "--previous",
        default=str(paths.ARTIFACTS / "bench" / "refiner_before_lean.onnx"),
        help="an earlier refiner.onnx timed against this one in the same run (default: the shipped "
        "refiner's graph before the lean rewrite; skipped when the file is missing)",
    )
    p.add_argument(
        "--also-previous",
        action="append",
        default=[],
        metavar="ONNX",
        help="more earlier refiner.onnx files to time against this one (e.g. the last release's, from git); "
        "every previous graph is compared at every agent count (vs_previous_by_agents)",
    )
    p.add_argument(
        "--previous-baseline",
        metavar="ONNX",
        help="an earlier baseline.onnx timed against --model-dir's at every agent count, in blocks as the "
        "refiner graphs are (baseline_vs_previous_by_agents); unlike --previous, a missing file is an error",
    )
    p.add_argument("--report", help="write the JSON report here")
    p.set_defaults(func=run)
