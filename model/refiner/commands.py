"""`srefiner train-refiner` (one run), `srefiner ablations` (one run per topology variant) and `srefiner
truncate-refiner` (a trained refiner cut to its first iterations)."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from model.cli_args import add_training_args, training_overrides
from model.refiner.config import TOPOLOGIES, load_config

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "refiner.json"


def _common(p: argparse.ArgumentParser) -> None:
    add_training_args(p, DEFAULT_CONFIG, "--set context=false --set dim=128")
    p.add_argument("--cache-dir")
    p.add_argument("--pred-dir")
    p.add_argument("--data-root", type=Path)
    p.add_argument("--fallback-modes", choices=("none", "physics", "gt_noise"))


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("train-refiner", help="train the SRefiner on cached scenes and predictions")
    _common(p)
    p.add_argument("--topology", choices=TOPOLOGIES)
    p.add_argument("--out", dest="out_dir")
    p.set_defaults(func=train_cli)
    a = subparsers.add_parser("ablations", help="train one refiner per topology variant and tabulate them")
    _common(a)
    a.add_argument("--topologies", nargs="+", choices=TOPOLOGIES, default=list(TOPOLOGIES))
    a.add_argument("--out", dest="out_dir", default="runs/ablations")
    a.set_defaults(func=ablations_cli)
    t = subparsers.add_parser(
        "truncate-refiner",
        help="a refiner checkpoint cut to its first N iterations (model.refiner.truncate): a cheaper graph whose "
        "output is the original's N-th iteration, to export or fine-tune (train-refiner --set "
        "init_checkpoint=<it> --set iters=N)",
    )
    t.add_argument("--checkpoint", type=Path, required=True, help="a refiner checkpoint (best.pt, last.pt, refiner.pt)")
    t.add_argument("--iters", type=int, required=True, help="iterations to keep, 1 .. the checkpoint's")
    t.add_argument("--out", type=Path, required=True, help="the cut checkpoint (.pt)")
    t.set_defaults(func=truncate_cli)


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    return training_overrides(args, "cache_dir", "pred_dir", "fallback_modes")


def train_cli(args: argparse.Namespace) -> int:
    from model.refiner.train import run

    overrides = _overrides(args)
    for key in ("topology", "out_dir"):  # the flags win over --set topology=... / out_dir=...
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    cfg = load_config(args.config, **overrides)
    best = run(cfg, resume=args.resume, data_root=args.data_root)
    print(json.dumps(best))
    return 0


def ablations_cli(args: argparse.Namespace) -> int:
    from model.refiner.train import run

    base = load_config(args.config, **_overrides(args))
    table = {}
    for t in args.topologies:
        cfg = replace(base, out_dir=str(Path(args.out_dir) / t), model=replace(base.model, topology=t))
        table[t] = run(cfg, resume=args.resume, data_root=args.data_root)
        print(json.dumps({t: table[t]}))
    out = Path(args.out_dir) / "ablations.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(table, indent=2))
    print(f"wrote {out}")
    return 0


def truncate_cli(args: argparse.Namespace) -> int:
    from model.harness import load_checkpoint, save_checkpoint
    from model.refiner.truncate import truncated

    try:
        cut = truncated(load_checkpoint(args.checkpoint), args.iters)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"truncate-refiner: {e}") from e
    save_checkpoint(args.out, cut["config"], cut["state_dict"], cut["meta"])
    print(f"{args.checkpoint} -> {args.out}: {args.iters} of {cut['meta']['truncated']['from_iters']} iterations")
    return 0
