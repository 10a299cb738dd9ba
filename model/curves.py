"""`srefiner curves`: validation minJointFDE per epoch of refiner runs (their log.jsonl), as one PNG."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("curves", help="plot the validation curves of refiner runs (PNG)")
    p.add_argument("--runs", type=Path, nargs="+", required=True, help="run directories with log.jsonl")
    p.add_argument("--out", type=Path, required=True, help="PNG file")
    p.add_argument("--title", default="refiner runs: validation minJointFDE per epoch")
    p.set_defaults(func=main)


def epoch_records(run: Path) -> list[dict]:
    """The per-epoch records of a refiner run (kind == "epoch"), in order; raises if there are none."""
    log = run / "log.jsonl"
    if not log.is_file():
        raise SystemExit(f"{run}: no log.jsonl")
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    epochs = [r for r in rows if r.get("kind") == "epoch" and "minJointFDE" in r]
    if not epochs:
        raise SystemExit(f"{log}: no validated epoch yet")
    return epochs


def main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    inputs = []
    for run in args.runs:
        recs = epoch_records(run)
        ax.plot([r["epoch"] for r in recs], [r["minJointFDE"] for r in recs], marker="o", label=run.name)
        inputs.append(recs[-1]["input_minJointFDE"])
    for value in sorted(set(round(v, 4) for v in inputs)):
        ax.axhline(value, color="grey", linestyle="--", linewidth=1)
        ax.annotate(f"input {value:.3f}", (ax.get_xlim()[0], value), fontsize=8, color="grey", va="bottom")
    ax.set_xlabel("epoch")
    ax.set_ylabel("validation minJointFDE (m)")
    ax.set_title(args.title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    return 0
