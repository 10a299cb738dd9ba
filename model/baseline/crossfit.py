"""`srefiner crossfit`: out-of-fold baseline modes for training the refiner.

A forecaster fits its own training scenes far better than unseen ones (the shipped baseline: minJointFDE 0.72 on
training scenes, 0.84 on validation), so a refiner trained on its in-sample modes learns that "change nothing"
is best. Cross-fitting gives every training scene modes from a baseline that never saw its recording:

1. `fold_split` splits the training recordings into k folds by whole recording, stratified by location;
2. fold f's baseline trains on the other k - 1 folds and is validated on fold f after every epoch;
3. its *last* epoch (not the best on fold f, which would pick by the held-out data) predicts fold f; those
   modes are scored on the whole fold (`crossfit.json`: per fold, next to the served baseline on validation).
   Per-epoch validation runs on `--max-val-scenes` of fold f only as a progress monitor.

Validation recordings get the shipped full-data baseline's modes, as at serving time. The prediction files
(`model.refiner.data` format) of all folds and of validation land in one `--pred-dir` that `train-refiner
--pred-dir` reads. Resumable: a fold whose `oof.json` exists is skipped; an unfinished fold resumes from its
`last.pt`.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from model import paths


def location(recording: str) -> str:
    """ "DR_USA_Roundabout_FT/vehicle_tracks_000" -> "DR_USA_Roundabout_FT"."""
    return recording.split("/")[0]


def fold_split(recordings: Sequence[str], k: int) -> list[list[str]]:
    """Whole recordings into k folds, stratified by location (deterministic, order-independent).

    Per location (sorted), its sorted recordings are dealt round-robin, starting at the fold after the one
    the previous location ended on, so folds differ in size by at most one recording per location and every
    location with at least k recordings is in every fold.

    Raises:
        ValueError: k < 2, or fewer recordings than folds.
    """
    if k < 2:
        raise ValueError(f"cross-fitting needs at least 2 folds, got {k}")
    if len(set(recordings)) < k:
        raise ValueError(f"{len(set(recordings))} recordings cannot fill {k} folds")
    by_loc: dict[str, list[str]] = defaultdict(list)
    for r in sorted(set(recordings)):
        by_loc[location(r)].append(r)
    folds: list[list[str]] = [[] for _ in range(k)]
    start = 0
    for loc in sorted(by_loc):
        for j, rec in enumerate(by_loc[loc]):
            folds[(start + j) % k].append(rec)
        start = (start + len(by_loc[loc])) % k
    return folds


def register(sub: argparse._SubParsersAction) -> None:
    from model.baseline.commands import add_train_args
    from model.cli_args import add_data_args

    p = sub.add_parser("crossfit", help="k fold baselines, each predicting the training recordings it never saw")
    add_data_args(p)
    add_train_args(p)
    p.add_argument("--folds", type=int, default=2, help="k >= 2 (every location in every fold needs k <= 3 here)")
    p.add_argument("--out", type=Path, default=Path("runs/crossfit"), help="one fold_F/ run folder per fold")
    p.add_argument(
        "--pred-dir",
        type=Path,
        default=paths.OOF_PREDICTIONS,
        help="out-of-fold prediction files (+ the shipped baseline's on validation)",
    )
    p.add_argument(
        "--fold",
        type=int,
        default=None,
        help="run (or, with --from-checkpoints, predict) only this fold (folds can run in parallel processes); "
        "the summary and the validation modes are written by the run that finds every fold done",
    )
    p.add_argument(
        "--from-checkpoints",
        type=Path,
        default=None,
        metavar="DIR",
        help="no training: fold F's modes come from DIR/fold_F.pt (e.g. artifacts/crossfit, the fold "
        "baselines this project's refiner was trained on) with the folds of DIR/folds.json",
    )
    p.add_argument(
        "--val-checkpoint",
        type=Path,
        default=paths.BASELINE_CHECKPOINT,
        help="the baseline whose modes the validation recordings get (the one that is served)",
    )
    p.set_defaults(func=crossfit_main)


def run_fold(args: argparse.Namespace, folds: list[list[str]], f: int) -> None:
    """Train fold f's baseline on the other folds, predict fold f with its last epoch, write fold_f/oof.json."""
    from model.baseline.commands import fit_baseline
    from model.baseline.predict import predict_recordings

    run, held_out = args.out / f"fold_{f}", folds[f]
    rest = [r for g, fold in enumerate(folds) if g != f for r in fold]
    fit_baseline(args, rest, held_out, run)
    held_out_metrics = predict_recordings(run / "last.pt", held_out, args, args.pred_dir)
    log = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    last = [r for r in log if r.get("kind") == "epoch"][-1]  # the epoch record of last.pt
    monitor = {k: last[k] for k in ("minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper", "scenes")}
    (run / "oof.json").write_text(
        json.dumps(
            {
                "fold": f,
                "train_recordings": len(rest),
                "held_out_recordings": held_out,
                "epochs": last["epoch"],
                "train_seconds": last["train_seconds"],
                "held_out": held_out_metrics,
                "monitor_last_epoch": monitor,
            },
            indent=2,
        )
    )


def predict_from_checkpoints(args: argparse.Namespace, src: Path) -> int:
    """Out-of-fold modes from committed fold baselines: `src/folds.json` and `src/fold_F.pt`.

    Every fold, or only `args.fold` (folds can be predicted in parallel processes, or each as soon as its
    baseline exists). Each predicted fold leaves `pred_dir/fold_F.json` (its checkpoint and held-out metrics); the
    run that finds every fold's record from `src` also writes the served baseline's validation modes.
    """
    from model.baseline.predict import predict_recordings

    folds_file = src / "folds.json"
    if not folds_file.is_file():
        raise SystemExit(f"--from-checkpoints {src}: no folds.json")
    folds = json.loads(folds_file.read_text())
    todo = _folds_to_run(args.fold, len(folds), str(folds_file))
    ckpts = [src / f"fold_{f}.pt" for f in range(len(folds))]
    for f in todo:  # every checkpoint checked before the first prediction starts
        if not ckpts[f].is_file():
            raise SystemExit(f"--from-checkpoints {src}: no {ckpts[f].name} for fold {f}")
    args.pred_dir.mkdir(parents=True, exist_ok=True)
    for f in todo:
        held_out = predict_recordings(ckpts[f], folds[f], args, args.pred_dir)
        record = {"fold": f, "checkpoint": str(ckpts[f]), "held_out": held_out}
        (args.pred_dir / f"fold_{f}.json").write_text(json.dumps(record, indent=2))
        print(json.dumps(record))
    missing = [f for f, ckpt in enumerate(ckpts) if not _predicted(args.pred_dir / f"fold_{f}.json", ckpt)]
    if missing:
        print(
            f"folds {missing} not predicted into {args.pred_dir} yet: the run that finds every fold predicted "
            "writes the validation modes"
        )
        return 0
    print(json.dumps({"validation": validation_modes(args)}))
    return 0


def _predicted(record: Path, ckpt: Path) -> bool:
    """Whether a fold's record (`pred_dir/fold_F.json`) says its held-out modes came from `ckpt`."""
    return record.is_file() and json.loads(record.read_text()).get("checkpoint") == str(ckpt)


def _folds_to_run(fold: int | None, k: int, source: str) -> list[int]:
    """The folds one call runs: `fold` (`--fold`) alone, or all k; a fold outside 0..k-1 is refused (source: where
    k comes from, for the message)."""
    if fold is None:
        return list(range(k))
    if not 0 <= fold < k:
        raise SystemExit(f"--fold {fold}: {source} has folds 0..{k - 1}")
    return [fold]


def validation_modes(args: argparse.Namespace) -> dict:
    """Write the served baseline's (`--val-checkpoint`) modes of the validation recordings; returns their metrics."""
    from model.baseline.predict import predict_recordings
    from model.data.split import val_recordings

    val = predict_recordings(args.val_checkpoint, val_recordings(args.data_root), args, args.pred_dir)
    return {"checkpoint": str(args.val_checkpoint), **val}


def crossfit_main(args: argparse.Namespace) -> int:
    import torch

    from model.baseline.commands import train_config
    from model.data.split import train_recordings

    torch.set_num_threads(train_config(args).num_threads)
    if args.from_checkpoints is not None:
        return predict_from_checkpoints(args, args.from_checkpoints)
    todo = _folds_to_run(args.fold, args.folds, f"--folds {args.folds}")
    folds = fold_split(train_recordings(args.data_root), args.folds)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "folds.json").write_text(json.dumps(folds, indent=2))
    for f in todo:
        if not (args.out / f"fold_{f}" / "oof.json").exists():
            run_fold(args, folds, f)
    missing = [f for f in range(args.folds) if not (args.out / f"fold_{f}" / "oof.json").exists()]
    if missing:
        print(f"folds {missing} not done yet: the run that finishes last writes the summary")
        return 0
    report = [json.loads((args.out / f"fold_{f}" / "oof.json").read_text()) for f in range(args.folds)]
    for r in report:
        print(json.dumps({k: v for k, v in r.items() if k != "held_out_recordings"}))
    summary = {"folds": report, "validation": validation_modes(args)}
    (args.out / "crossfit.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({"validation": summary["validation"]}))
    print(f"wrote {args.pred_dir} (out-of-fold train modes + {args.val_checkpoint} on validation)")
    return 0
