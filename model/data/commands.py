"""`srefiner data preprocess|stats`: build the scene cache and print dataset statistics."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from model import paths
from model.data.interaction import default_data_root


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("data", help="scene cache: preprocess, stats")
    sub = parser.add_subparsers(dest="data_command", required=True)
    for name, func, helptext in (
        ("preprocess", run_preprocess, "build the scene cache (one .npz per recording and per map)"),
        ("stats", run_stats, "print scene / agent / lane counts and distributions per split"),
    ):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--data-root", type=Path, default=default_data_root())
        p.add_argument("--cache-dir", type=Path, default=paths.SCENE_CACHE)
        p.add_argument("--workers", type=int, default=2)
        p.set_defaults(func=func)


def run_preprocess(args: argparse.Namespace) -> int:
    from model.data.cache import preprocess
    from model.data.split import all_recordings

    start = time.perf_counter()
    recordings = all_recordings(args.data_root)
    scenes = preprocess(args.data_root, args.cache_dir, recordings, workers=args.workers)
    print(f"{len(recordings)} recordings, {scenes} scenes -> {args.cache_dir} in {time.perf_counter() - start:.1f} s")
    return 0


def _dist(name: str, values: np.ndarray) -> str:
    if len(values) == 0:
        return f"  {name:<14} (none)"
    q = np.percentile(values, [50, 90, 99])
    return (
        f"  {name:<14} min {values.min():>4}  p50 {q[0]:>6.1f}  p90 {q[1]:>6.1f}  p99 {q[2]:>6.1f}"
        f"  max {values.max():>4}"
    )


def run_stats(args: argparse.Namespace) -> int:
    from model.data.cache import preprocess
    from model.data.dataset import SceneDataset
    from model.data.split import split_recordings

    preprocess(args.data_root, args.cache_dir, split_recordings(args.data_root, "all"), workers=args.workers)
    for split in ("all", "train", "val"):
        recordings = split_recordings(args.data_root, split)
        ds = SceneDataset(args.cache_dir, recordings, data_root=args.data_root)
        scored = ds.num_scored()
        print(f"{split}: {len(recordings)} recordings, {len(ds)} scenes, {int(scored.sum())} scored agents")
        print(_dist("context agents", ds.num_agents()))
        print(_dist("scored agents", scored))
        print(_dist("lanes", ds.num_lanes()))
    return 0
