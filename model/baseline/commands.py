"""`srefiner train-baseline`, `average-baseline` and `predict-cache`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from model import paths
from model.cli_args import add_data_args, add_training_args, take, training_overrides
from model.data.scene import VIEWS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train-baseline", help="train the joint baseline forecaster (resumable)")
    add_data_args(p)
    p.add_argument("--out", type=Path, default=Path("runs/baseline"), help="checkpoints and log.jsonl")
    add_train_args(p)
    p.set_defaults(func=train_main)

    v = sub.add_parser("average-baseline", help="average the weights of a run's last epochs and validate them")
    add_data_args(v)
    v.add_argument("checkpoints", type=Path, nargs="+", help="epoch_E.pt files of one run")
    v.add_argument("--meta-from", type=Path, required=True, help="checkpoint whose lineage and configs are kept")
    v.add_argument("--out", type=Path, required=True)
    v.add_argument("--threads", type=int, default=2)
    v.set_defaults(func=average_main)

    q = sub.add_parser("predict-cache", help="cache the baseline's K joint modes for every scene of both splits")
    add_data_args(q)
    q.add_argument("--checkpoint", type=Path, default=paths.BASELINE_CHECKPOINT)
    q.add_argument("--pred-dir", type=Path, default=paths.BASELINE_PREDICTIONS)
    q.add_argument("--threads", type=int, default=2)
    q.add_argument(
        "--embeddings",
        action="store_true",
        help="also store each (agent, mode)'s decoder embedding (float16; the embedding-aware refiner)",
    )
    q.add_argument(
        "--view",
        choices=VIEWS,
        default="full",
        help="what the baseline reads of each scene: everything, only each agent's present pose, or no lanes "
        "(a degraded forecaster's modes, e.g. as a refiner training source: degraded_pred_dir)",
    )
    q.set_defaults(func=predict_cache_main)


def add_train_args(p: argparse.ArgumentParser) -> None:
    """Options of one baseline run (`train-baseline`, each fold of `crossfit`)."""
    from model.baseline.train import DEFAULT_CONFIG

    add_training_args(p, DEFAULT_CONFIG, "--set final_reg_weight=1 --set keep_epochs=1 --set refine_stage=true")
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="start from this checkpoint's weights and network config (fresh optimiser and schedule; "
        "--resume wins over it)",
    )


def train_config(args: argparse.Namespace):  # noqa: ANN201
    """The baseline TrainConfig that the parsed `train-baseline` / `crossfit` options describe."""
    from model.baseline.train import load_config

    init = {"init_from": str(args.init_from)} if args.init_from is not None else {}
    try:
        return load_config(args.config, **training_overrides(args), **init)
    except (ValueError, TypeError) as e:
        raise SystemExit(f"train-baseline: {e}") from e


def train_main(args: argparse.Namespace) -> int:
    from model.data.split import train_recordings, val_recordings

    fit_baseline(args, train_recordings(args.data_root), val_recordings(args.data_root), args.out)
    return 0


def fit_baseline(args: argparse.Namespace, train_recs: list[str], val_recs: list[str], out: Path) -> Path:
    """Train (or resume with --resume) one baseline on `train_recs`, validated on `val_recs` after every epoch.

    Returns the shippable checkpoint `out/baseline.pt` (the best epoch on `val_recs`); `out/last.pt` holds the
    last epoch.
    """
    from model.baseline.train import fit
    from model.data.dataset import SceneDataset

    cfg = train_config(args)
    for name, recs in (("training", train_recs), ("validation", val_recs)):
        if not recs:
            raise SystemExit(f"train-baseline: no {name} recordings under {args.data_root} (model/data/split.py)")
    train = take(SceneDataset(args.cache_dir, train_recs, args.data_root), cfg.max_train_scenes, cfg.seed)
    val = take(SceneDataset(args.cache_dir, val_recs, args.data_root), cfg.max_val_scenes, 0)
    return fit(cfg, out, train, val, list(val_recs), args.resume)


def average_main(args: argparse.Namespace) -> int:
    import torch

    from model.baseline.average import average_checkpoints
    from model.baseline.network import model_from_checkpoint
    from model.baseline.train import validate
    from model.data.dataset import SceneDataset, iter_batches
    from model.data.split import val_recordings
    from model.harness import save_checkpoint

    for path in [*args.checkpoints, args.meta_from]:
        if not path.is_file():
            raise SystemExit(f"{path}: no such checkpoint")
    torch.set_num_threads(args.threads)
    ckpt = average_checkpoints(args.checkpoints, args.meta_from)
    model = model_from_checkpoint(ckpt)
    val = SceneDataset(args.cache_dir, val_recordings(args.data_root), args.data_root)
    ckpt["meta"]["val_metrics"] = validate(model, iter_batches(val, 64, shuffle=False, seed=0))
    ckpt["meta"]["best"] = ckpt["meta"]["val_metrics"]["minJointFDE"]
    save_checkpoint(args.out, **ckpt)
    print(json.dumps({"averaged_epochs": ckpt["meta"]["averaged_epochs"], "val": ckpt["meta"]["val_metrics"]}))
    return 0


def predict_cache_main(args: argparse.Namespace) -> int:
    from model.baseline.predict import cache_predictions

    cache_predictions(args)
    return 0
