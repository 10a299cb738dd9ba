"""A trained refiner cut to its first N refinement iterations: a cheaper graph with the same first outputs.

Iteration i of `SRefiner.forward` reads only the modes, the scene and iterations 1 .. i-1 (its stages, its row of
`iter_embed` and the shared modules), so a network that stops after N iterations computes Y_1 .. Y_N bit for bit
as the original does. And since the training loss covers every iteration's output, the cut is itself a trained
refiner (how good is measured, not assumed: docs/refiner_history.md, refiner 0.9.0). Kept: every tensor except
the stages of iterations N+1 .. I (`stages.<it * segments + s>`; with shared stages every stage stays) and the rows
of `iter_embed` beyond N. The config is the original's with `iters` = N; the meta keeps the original's training
record (run config, epoch, step, time, lineage) and adds the cut (`truncated`, composed over repeated cuts), so the
sidecar of an export still names the run the weights came from. Export it as it is, or fine-tune it with
`srefiner train-refiner --set init_checkpoint=<it> --set iters=N` (the training configuration has its own `iters`).
"""

from __future__ import annotations

from typing import Any

from model.refiner.config import refiner_config_from_dict

TRAINING_RECORD = ("train_config", "epoch", "step", "train_seconds", "lineage")  # meta keys a cut keeps


def truncated(ckpt: dict[str, Any], iters: int) -> dict[str, Any]:
    """`ckpt` ({config, state_dict, meta}, `model.harness` schema) with only its first `iters` iterations.

    Raises ValueError for `iters` outside 1 .. the checkpoint's iterations.
    """
    cfg = refiner_config_from_dict(ckpt["config"])
    if not 1 <= iters <= cfg.iters:
        raise ValueError(f"iters must be in 1..{cfg.iters} (the checkpoint's iterations), not {iters}")
    stages = (1 if cfg.shared_iterations else iters) * cfg.segments  # as SRefiner.__init__ builds them
    state = ckpt["state_dict"]
    kept = {k: v.clone() for k, v in state.items() if not (k.startswith("stages.") and int(k.split(".")[1]) >= stages)}
    kept["iter_embed"] = state["iter_embed"][:iters].clone()
    # the same weights: the cut keeps its run's record (minus the validation figure, which was the I-th output's)
    meta = {k: v for k, v in ckpt["meta"].items() if k in TRAINING_RECORD}
    first = ckpt["meta"].get("truncated", {}).get("from_iters", cfg.iters)  # a cut of a cut names the original
    meta["truncated"] = {"from_iters": first, "iters": iters}
    return {"config": {**ckpt["config"], "iters": iters}, "state_dict": kept, "meta": meta}
