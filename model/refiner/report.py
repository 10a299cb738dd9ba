"""`srefiner refiner-report`: the ablation table and the robustness check, from trained refiner runs.

For every run directory (one per topology variant, each with best.pt) the refiner is applied in torch to the
validation scenes with the cached baseline modes (or to another forecaster's modes, `--forecaster physics`)
and scored with the same metric code as everything else: minJointADE/FDE, both minJointMR definitions, the
relative FDE change, and two safety figures before/after refinement over the scored agents: colliding-pair
rate within one predicted world (oriented boxes) and off-lane waypoint rate (farther than half the lane width
from every centerline). `--per-recording` adds the same rows for each validation recording (batches then never
span two recordings), to see whether a change holds across recordings and locations.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from model import io_spec, paths
from model.cli_args import add_data_args, parse_settings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("refiner-report", help="ablation / robustness table of trained refiner runs on val")
    add_data_args(p)
    p.add_argument("--runs", type=Path, nargs="+", required=True, help="run directories with best.pt")
    p.add_argument(
        "--checkpoint",
        choices=("best", "last"),
        default="best",
        help="best.pt (best validation epoch) or last.pt (every run after the same number of epochs)",
    )
    p.add_argument("--pred-dir", type=Path, default=paths.BASELINE_PREDICTIONS)
    p.add_argument(
        "--forecaster",
        choices=("baseline", "physics"),
        default="baseline",
        help="input modes: cached baseline predictions or the physics reference",
    )
    p.add_argument(
        "--no-history",
        action="store_true",
        help="the refiner sees only each agent's present pose (a Refine request without history_xy)",
    )
    p.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="KEY=JSON",
        help="inference-time change of every run's network, e.g. topology=full_static "
        "(model.refiner.network.INFERENCE_OVERRIDES)",
    )
    p.add_argument(
        "--per-recording",
        action="store_true",
        help="also score every validation recording on its own (report key per_recording); batches then never "
        "span two recordings, so the overall rows can differ from a run without it by float rounding of padding",
    )
    p.add_argument("--max-val-scenes", type=int, default=0, help="0 = every validation scene")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", type=Path, required=True, help="JSON report; a Markdown table is written beside it")
    p.set_defaults(func=main)


class Scores:
    """Accumulated metrics and safety counts of one set of predictions."""

    def __init__(self) -> None:
        from model.metrics import Accumulator

        self.acc = Accumulator()
        self.coll = [0, 0]
        self.off = [0, 0]

    def update(self, pred: np.ndarray, batch) -> None:  # noqa: ANN001
        from model.metrics import score_batch
        from model.safety import collision_counts, offlane_counts

        score_batch(self.acc, pred, batch)
        scored = batch.scored & batch.agent_mask
        c = collision_counts(pred, batch.size, scored, batch.pose[..., 2])
        o = offlane_counts(pred, batch.lanes, batch.lane_attr, batch.lane_mask, scored)
        self.coll = [self.coll[0] + c[0], self.coll[1] + c[1]]
        self.off = [self.off[0] + o[0], self.off[1] + o[1]]

    def result(self) -> dict[str, float]:
        r = self.acc.result()
        return {
            **{k: r[k] for k in ("minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper", "scenes")},
            "collision_rate": self.coll[0] / max(1, self.coll[1]),
            "offlane_rate": self.off[0] / max(1, self.off[1]),
        }


def main(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from model.batching import batches_by_key, subset_indices
    from model.data.dataset import SceneDataset
    from model.data.scene import collate, hide_history
    from model.data.split import val_recordings
    from model.physics import physics_modes
    from model.refiner.data import Predictions
    from model.refiner.network import build_from_checkpoint

    torch.set_num_threads(args.threads)
    start = time.time()
    recs = val_recordings(args.data_root)
    ds = SceneDataset(args.cache_dir, recs, data_root=args.data_root)
    preds = Predictions(args.pred_dir, recs) if args.forecaster == "baseline" else None
    overrides = parse_settings(args.override, "--override")
    models = {str(r): build_from_checkpoint(Path(r) / f"{args.checkpoint}.pt", overrides)[0] for r in args.runs}
    scenes = subset_indices(len(ds), args.max_val_scenes, 0)
    keys = [ds.scene_id(int(j))[0] if args.per_recording else "" for j in scenes]
    total = new_scores(models)
    per_rec: dict[str, dict[str, Scores]] = {}
    for idx in tqdm(batches_by_key(scenes, keys, args.batch_size), desc="refiner-report", unit="batch"):
        batch = collate([ds[int(j)] for j in idx])
        ids = [ds.scene_id(int(j)) for j in idx]
        sinks = [total] + ([per_rec.setdefault(ids[0][0], new_scores(models))] if args.per_recording else [])
        modes = preds.batch(ids, batch.pose.shape[1]) if preds is not None else physics_modes(batch)
        for sink in sinks:
            sink["input"].update(modes, batch)
        seen = hide_history(batch, batch.agent_mask) if args.no_history else batch
        feeds = {**{k: torch.from_numpy(v) for k, v in seen.as_dict().items()}, "modes": torch.from_numpy(modes)}
        with torch.no_grad():
            for name, model in models.items():
                extra = {}
                if model.model.cfg.mode_embed_dim > 0:
                    if preds is None:
                        raise SystemExit(f"{name} reads the baseline's mode embeddings: use --forecaster baseline")
                    extra["mode_embed"] = torch.from_numpy(preds.embeds(ids, batch.pose.shape[1]))
                net_in = io_spec.REFINER_CONTRACT.feeds(feeds).values()
                out = model(*net_in, **extra).numpy()
                for sink in sinks:
                    sink[name].update(out, batch)
    rows = score_rows(total)
    report = {
        "forecaster": args.forecaster,
        "refiner_history": "none" if args.no_history else "full",
        "checkpoint": args.checkpoint,
        "overrides": overrides,
        "val_recordings": recs,
        "seconds": round(time.time() - start, 1),
        "rows": rows,
    }
    if args.per_recording:
        report["per_recording"] = {r: score_rows(s) for r, s in per_rec.items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    table = markdown_table(rows)
    if args.per_recording:
        table += "\n" + recording_table(report["per_recording"])
    args.out.with_suffix(".md").write_text(table)
    print(table)
    return 0


def new_scores(runs: dict[str, object]) -> dict[str, Scores]:
    """Empty `Scores` for the input modes and for each run."""
    return {"input": Scores()} | {k: Scores() for k in runs}


def score_rows(scores: dict[str, Scores]) -> dict[str, dict[str, float]]:
    """`new_scores` accumulated -> {"input": metrics, run: metrics + fde_change relative to the input}."""
    base = scores["input"].result()
    rows = {"input": base}
    for name, s in scores.items():
        if name == "input":
            continue
        r = s.result()
        r["fde_change"] = r["minJointFDE"] / base["minJointFDE"] - 1.0
        rows[name] = r
    return rows


def recording_table(per_rec: dict[str, dict[str, dict[str, float]]]) -> str:
    """One line per recording: scenes, the input's minJointFDE and each run's minJointFDE change."""
    runs = [k for k in next(iter(per_rec.values()), {}) if k != "input"]
    head = "| recording | scenes | input minJointFDE | "
    head += " | ".join(f"{r}: FDE change" for r in runs) + " |\n"
    head += "|---" * (3 + len(runs)) + "|\n"
    lines = [
        f"| {rec} | {int(rows['input']['scenes'])} | {rows['input']['minJointFDE']:.3f} | "
        + " | ".join(f"{100 * rows[r]['fde_change']:+.2f} %" for r in runs)
        + " |"
        for rec, rows in per_rec.items()
    ]
    return head + "\n".join(lines) + "\n"


def markdown_table(rows: dict[str, dict[str, float]]) -> str:
    head = (
        "| run | minJointADE | minJointFDE | minJointMR (INTERPRET) | minJointMR (paper) | FDE change "
        "| collision rate | off-lane rate |\n|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for name, r in rows.items():
        change = f"{100 * r['fde_change']:+.1f} %" if "fde_change" in r else "–"
        lines.append(
            f"| {Path(name).name} | {r['minJointADE']:.3f} | {r['minJointFDE']:.3f} | {r['minJointMR']:.3f} "
            f"| {r['minJointMR_paper']:.3f} | {change} | {r['collision_rate']:.4f} | {r['offlane_rate']:.4f} |"
        )
    return head + "\n".join(lines) + "\n"
