"""`srefiner bench`: in-process refiner latency, eager torch vs onnxruntime, on real scenes.

Per-scene latency (B=1) at 8, 16, 32, 64 agents, and batched throughput (B scenes per run). Scenes are real
INTERACTION windows (model.data); a scene with fewer agents than wanted gets copies of its own agents
shifted by 200 m (outside every neighbourhood radius), one with more is cut to the nearest agents.
Input modes come from the shipped baseline ONNX. Both runtimes use one thread.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

AGENT_COUNTS = (8, 16, 32, 64)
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
    from service.client_cli import baseline_modes

    modes, _ = baseline_modes(scenes, model_dir)
    return [
        {
            "modes": m[None],
            "hist_xy": s.hist_xy[None],
            "hist_mask": s.hist_mask[None],
            "pose": s.pose[None],
            "agent_mask": np.ones((1, s.num_agents), bool),
            "lanes": s.lanes[None],
            "lane_attr": s.lane_attr[None],
            "lane_mask": np.ones((1, s.num_lanes), bool),
        }
        for s, m in zip(scenes, modes, strict=True)
    ]


def run(args: argparse.Namespace) -> int:
    import onnxruntime as ort

    from service.client_cli import load_scenes

    scenes = load_scenes(args.data_root, args.recording, args.scenes, args.cache_dir)
    feeds = refiner_feeds(scenes, args.model_dir)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(
        str(Path(args.model_dir) / "refiner.onnx"), opts, providers=["CPUExecutionProvider"]
    )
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
    text = json.dumps(report, indent=2)
    if args.report:
        Path(args.report).write_text(text + "\n")
    print(text)
    return 0


def _batched(sess: Any, names: list[str], feeds: list[dict[str, np.ndarray]], b: int, iters: int) -> dict:
    a = max(f["pose"].shape[1] for f in feeds[:b])
    lanes = max(f["lanes"].shape[1] for f in feeds[:b])
    batch = {}
    for k in names:
        width = lanes if k.startswith("lane") else a
        parts = [
            np.pad(f[k][0], [(0, width - f[k].shape[1])] + [(0, 0)] * (f[k].ndim - 2)) for f in feeds[:b]
        ]
        batch[k] = np.stack(parts)
    t = _timeit(lambda: sess.run(None, {k: batch[k] for k in names}), max(3, iters // 5))
    return {"scenes_per_run": len(feeds[:b]), **t, "scenes_per_s": len(feeds[:b]) / (t["mean_ms"] / 1e3)}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="in-process refiner latency: eager torch vs onnxruntime")
    p.add_argument("--model-dir", default="artifacts", help="refiner.onnx and baseline.onnx (input modes)")
    p.add_argument("--refiner-ckpt", help="checkpoint for the eager torch numbers (needs torch)")
    p.add_argument("--data-root", help="INTERACTION root (default $SREFINER_DATA_ROOT)")
    p.add_argument("--recording", default="DR_USA_Intersection_EP0/vehicle_tracks_000",
                   help="the scene tiled to each agent count (the README's bench figures use this default)")
    p.add_argument("--cache-dir", default=".cache/scenes")
    p.add_argument("--scenes", type=int, default=32)
    p.add_argument("--batch", type=int, default=32, help="scenes per batched run")
    p.add_argument("--iters", type=int, default=100)
    p.add_argument("--report", help="write the JSON report here")
    p.set_defaults(func=run)
