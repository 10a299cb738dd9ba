"""`srefiner evaluate`: the shipped ONNX models on every scene of every recording under a data root.

Report keys are a stable contract: {"scenes", "scored_agents", "baseline": {"minJointADE", "minJointFDE",
"minJointMR"}, "refined": {...}} with minJointMR the official INTERPRET definition, plus "models" (paths) and
"model_versions" (each model's sidecar version and sha256). `--predictions` writes, for
every scored agent, `agent_scene` (int [N]), `gt` (float32 [N, T, 2], scene frame), `baseline` and `refined`
(float32 [N, K, T, 2]).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from model.cli_args import add_data_args
from model.data.scene import VIEWS
from model.paths import ARTIFACTS

if TYPE_CHECKING:
    from model.data.scene import SceneBatch

# the baseline reading each scene view (model.data.scene.VIEWS: "baseline", "baseline-no-history", ...), then physics
FORECASTERS = (*(f"baseline-{v}".removesuffix("-full") for v in VIEWS), "physics")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="evaluate the shipped models on every scene under --data-root")
    add_data_args(p)
    p.add_argument("--report", type=Path, required=True, help="metrics JSON to write")
    p.add_argument("--predictions", type=Path, default=None, help="also write per-agent predictions (.npz)")
    p.add_argument(
        "--model-dir", type=Path, default=ARTIFACTS, help="refiner.onnx and baseline.onnx (unless --forecaster-dir)"
    )
    p.add_argument(
        "--forecaster-dir",
        type=Path,
        default=None,
        help="take the forecaster (baseline.onnx + sidecar, the baseline's tensor contract) from this directory "
        "instead of --model-dir, e.g. a baseline you retrained or a cross-fitting fold's (`srefiner export "
        "--baseline-ckpt artifacts/crossfit/fold_0.pt --out DIR`); the refiner stays --model-dir's",
    )
    p.add_argument(
        "--forecaster",
        choices=FORECASTERS,
        default="baseline",
        help="whose modes are refined: baseline.onnx, baseline.onnx seeing only each agent's present "
        "pose or no lanes (degraded forecasters; the refiner still reads the history and the lanes), or the "
        "physics reference ('baseline' in the report then holds that forecaster)",
    )
    p.add_argument(
        "--no-history",
        action="store_true",
        help="the refiner sees only each agent's present pose, as for a Refine request without "
        "history_xy (the forecaster still reads the history)",
    )
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--threads", type=int, default=2)
    p.set_defaults(func=main)


def _metric_keys(result: dict[str, float]) -> dict[str, float]:
    return {k: result[k] for k in ("minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper")}


def forecaster_view(forecaster: str, batch: SceneBatch) -> SceneBatch:
    """What the baseline forecaster reads of `batch` for `--forecaster` (the refiner reads the whole batch)."""
    from model.data.scene import scene_view

    return scene_view(forecaster.removeprefix("baseline").removeprefix("-") or "full", batch)


def main(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from model.data.dataset import SceneDataset, iter_batches
    from model.data.scene import hide_history
    from model.data.split import all_recordings
    from model.metrics import Accumulator, score_batch
    from model.physics import physics_modes
    from tools.shipped_models import baseline_modes, load_baseline, load_refiner, refined_modes

    start = time.time()
    reads_baseline = args.forecaster.startswith("baseline")
    if args.forecaster_dir is not None and not reads_baseline:
        raise SystemExit(
            f"srefiner evaluate: --forecaster-dir names a baseline, but --forecaster {args.forecaster} uses none"
        )
    base_dir = args.model_dir if args.forecaster_dir is None else args.forecaster_dir
    # before any data is read, so a wrong directory fails at once (a ContractError naming the file: one line, tools.cli)
    base = load_baseline(base_dir, args.threads) if reads_baseline else None
    ref = load_refiner(args.model_dir, args.threads)
    recordings = all_recordings(args.data_root)
    if not recordings:
        raise SystemExit(f"{args.data_root}: no recordings (expected recorded_trackfiles/<LOCATION>/vehicle_tracks_*)")
    dataset = SceneDataset(args.cache_dir, recordings, data_root=args.data_root)
    acc_b, acc_r = Accumulator(), Accumulator()
    keep: dict[str, list[np.ndarray]] = {"agent_scene": [], "gt": [], "baseline": [], "refined": []}
    first = 0
    batches = iter_batches(dataset, args.batch_size, shuffle=False)
    for batch in tqdm(batches, total=-(-len(dataset) // args.batch_size), desc="evaluate", unit="batch"):
        if base is None:
            modes = physics_modes(batch)
        else:
            modes = baseline_modes(base, forecaster_view(args.forecaster, batch))
        score_batch(acc_b, modes, batch)
        seen = hide_history(batch, batch.agent_mask) if args.no_history else batch
        refined = refined_modes(ref, seen, modes) if ref is not None else None
        if refined is not None:
            score_batch(acc_r, refined, batch)
        if args.predictions:
            s, a = np.nonzero(batch.scored)
            keep["agent_scene"].append((s + first).astype(np.int64))
            keep["gt"].append(batch.fut_xy[s, a].astype(np.float32))
            keep["baseline"].append(modes[s, a].astype(np.float32))
            if refined is not None:
                keep["refined"].append(refined[s, a].astype(np.float32))
        first += batch.agent_mask.shape[0]
    rb = acc_b.result()
    report = {
        "scenes": int(rb["scenes"]),
        "scored_agents": int(rb["scored_agents"]),
        "baseline": _metric_keys(rb),
        "data_root": str(Path(args.data_root).resolve()),
        "recordings": len(recordings),
        "forecaster": args.forecaster,
        "refiner_history": "none" if args.no_history else "full",
        "models": {
            "baseline": str(base.path) if base else "physics reference",
            "refiner": str(ref.path) if ref else None,
        },
        "model_versions": {  # the sidecars' versions and the served files' sha256, which paths alone do not tell
            name: {"version": m.meta.version, "sha256": m.meta.sha256}
            for name, m in (("baseline", base), ("refiner", ref))
            if m
        },
        "seconds": round(time.time() - start, 1),
    }
    if ref is not None:
        report["refined"] = _metric_keys(acc_r.result())
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text(json.dumps(report, indent=2) + "\n")
    if args.predictions:
        arrays = {k: np.concatenate(v) for k, v in keep.items() if v}
        np.savez_compressed(args.predictions, **arrays)
    print(json.dumps(report, indent=2))
    return 0
