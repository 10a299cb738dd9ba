"""`srefiner train-baseline`, `average-baseline` and `predict-cache`."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from model import paths
from model.cli_args import add_data_args, take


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
    q.add_argument("--embeddings", action="store_true",
                   help="also store each (agent, mode)'s decoder embedding (float16; the embedding-aware refiner)")
    q.set_defaults(func=predict_cache_main)


def add_train_args(p: argparse.ArgumentParser) -> None:
    """Optimisation and network options of one baseline run (`train-baseline`, each fold of `crossfit`)."""
    from model.baseline.train import TrainConfig

    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--warmup-steps", type=int, default=300)
    p.add_argument("--final-weight", type=float, default=TrainConfig.final_weight,
                   help="winner selection by joint ADE + this x joint FDE (0 = by ADE alone)")
    p.add_argument("--final-reg-weight", type=float, default=TrainConfig.final_reg_weight,
                   help="extra regression weight on the winner's last step (0 = all steps alike)")
    p.add_argument("--init-from", type=Path, default=None,
                   help="start from this checkpoint's weights and network config (fresh optimiser and schedule)")
    p.add_argument("--refine-stage", action="store_true",
                   help="add the end-point refinement stage to the network (its offset starts at zero, so "
                        "--init-from weights are the exact starting point)")
    p.add_argument("--train-only", default="", help="train only parameters with this name prefix, e.g. 'refine.'")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt (wins over --init-from)")
    p.add_argument("--max-train-scenes", type=int, default=0, help="0 = all (for smoke runs)")
    p.add_argument("--max-val-scenes", type=int, default=0, help="0 = all")
    p.add_argument("--keep-epochs", type=int, default=5,
                   help="keep the weights of the last N epoch ends (OUT/epoch_E.pt) for `average-baseline`")


def train_main(args: argparse.Namespace) -> int:
    from model.data.split import train_recordings, val_recordings

    fit_baseline(args, train_recordings(args.data_root), val_recordings(args.data_root), args.out)
    return 0


def train_config(args: argparse.Namespace):  # noqa: ANN201
    """The baseline TrainConfig that the parsed `train-baseline` / `crossfit` options describe."""
    from model.baseline.train import TrainConfig

    cfg = replace(TrainConfig(), epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, threads=args.threads,
                  warmup_steps=args.warmup_steps, final_weight=args.final_weight, train_only=args.train_only,
                  final_reg_weight=args.final_reg_weight)
    if args.init_from is not None:
        cfg = replace(cfg, init_from=str(args.init_from), model=init_config(args.init_from))
    if args.refine_stage:
        cfg = replace(cfg, model=replace(cfg.model, refine_stage=True))
    return cfg


def fit_baseline(args: argparse.Namespace, train_recs: list[str], val_recs: list[str], out: Path) -> Path:
    """Train (or resume with --resume) one baseline on `train_recs`, validated on `val_recs` after every epoch.

    Returns the shippable checkpoint `out/baseline.pt` (the best epoch on `val_recs`); `out/last.pt` holds the
    last epoch.
    """
    from model.baseline.network import slim_checkpoint
    from model.baseline.train import Trainer, validate
    from model.batching import batch_indices
    from model.data.dataset import SceneDataset, iter_batches

    train = take(SceneDataset(args.cache_dir, train_recs, args.data_root), args.max_train_scenes)
    val = take(SceneDataset(args.cache_dir, val_recs, args.data_root), args.max_val_scenes)
    cfg = train_config(args)
    steps = -(-len(train) // cfg.batch_size)
    trainer = Trainer(cfg, out, steps)
    if args.resume and trainer.resume():
        print(f"resumed at epoch {trainer.epoch} step {trainer.step}")
    print(f"train scenes {len(train)}, val scenes {len(val)}, {steps} steps/epoch")
    while trainer.epoch < cfg.epochs:
        batches = batch_indices(train.num_agents(), cfg.batch_size, seed=cfg.seed + trainer.epoch)
        skip = trainer.step - trainer.epoch * steps
        rate = trainer.train_epoch(train, batches, skip)
        metrics = validate(trainer.model, iter_batches(val, 64, shuffle=False, seed=0))
        trainer.epoch += 1
        record = {"epoch": trainer.epoch, "step": trainer.step, "scenes_per_s": rate,
                  "train_seconds": trainer.train_seconds, "val": metrics}
        trainer.log(record)
        print(json.dumps(record))
        if metrics["minJointFDE"] < trainer.best_fde:
            trainer.best_fde = metrics["minJointFDE"]
            trainer.save("best", {"val_metrics": metrics, "val_recordings": list(val_recs)})
        trainer.save("last")
        if trainer.epoch > cfg.epochs - args.keep_epochs:
            trainer.save_weights(out / f"epoch_{trainer.epoch}.pt")
    slim_checkpoint(out / "best.pt", out / "baseline.pt")
    print(f"best val minJointFDE {trainer.best_fde:.3f}; shippable checkpoint {out / 'baseline.pt'}")
    return out / "baseline.pt"


def average_main(args: argparse.Namespace) -> int:
    import torch

    from model.baseline.average import average_checkpoints
    from model.baseline.network import model_from_checkpoint
    from model.baseline.train import validate
    from model.data.dataset import SceneDataset, iter_batches
    from model.data.split import val_recordings

    for path in [*args.checkpoints, args.meta_from]:
        if not path.is_file():
            raise SystemExit(f"{path}: no such checkpoint")
    torch.set_num_threads(args.threads)
    ckpt = average_checkpoints(args.checkpoints, args.meta_from)
    model = model_from_checkpoint(ckpt)
    val = SceneDataset(args.cache_dir, val_recordings(args.data_root), args.data_root)
    ckpt["val_metrics"] = validate(model, iter_batches(val, 64, shuffle=False, seed=0))
    ckpt["best_fde"] = ckpt["val_metrics"]["minJointFDE"]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    torch.save(ckpt, args.out)
    print(json.dumps({"averaged_epochs": ckpt["averaged_epochs"], "val": ckpt["val_metrics"]}))
    return 0


def init_config(path: Path):  # noqa: ANN201
    """Network config of the checkpoint to start from, with a clear error for a missing or foreign file."""
    import torch

    from model.baseline.network import BaselineConfig

    if not path.is_file():
        raise SystemExit(f"--init-from {path}: no such checkpoint")
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    if "config" not in ckpt or "state_dict" not in ckpt:
        raise SystemExit(f"--init-from {path}: not a baseline checkpoint (no 'config'/'state_dict')")
    return BaselineConfig(**ckpt["config"])


def predict_cache_main(args: argparse.Namespace) -> int:
    from model.baseline.predict import cache_predictions

    cache_predictions(args)
    return 0
