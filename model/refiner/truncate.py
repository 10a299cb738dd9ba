"""A trained refiner cut to its first N refinement iterations: a cheaper graph with the same first outputs.

Every iteration's output is trained (the loss covers Y_1 .. Y_I), so the first N iterations of a trained refiner
are a trained refiner of N iterations: Y_N of the cut network is bit for bit Y_N of the original. Kept: every
tensor except the stages of iterations N+1 .. I (`stages.<i>.*`, i >= N: unshared stages of one segment each) and
the rows of `iter_embed` beyond N. The config is the original's with `iters` = N; the meta keeps the original's
training record (run config, epoch, step, time, lineage) and adds the cut, so the sidecar of an export still names
the run the weights came from; the result can be exported as it is or fine-tuned (`--set init_checkpoint=...`).
"""

from __future__ import annotations

from typing import Any

from model.refiner.config import refiner_config_from_dict

TRAINING_RECORD = ("train_config", "epoch", "step", "train_seconds", "lineage")  # meta keys a cut keeps


def truncated(ckpt: dict[str, Any], iters: int) -> dict[str, Any]:
    """`ckpt` ({config, state_dict, meta}, `model.harness` schema) with only its first `iters` iterations.

    Raises ValueError for shared or segmented stages (one module serves several iterations) and for `iters`
    outside 1 .. the checkpoint's iterations.
    """
    cfg = refiner_config_from_dict(ckpt["config"])
    if cfg.shared_iterations or cfg.segments != 1:
        raise ValueError("only unshared stages of one segment each can be cut (shared_iterations=false, segments=1)")
    if not 1 <= iters <= cfg.iters:
        raise ValueError(f"iters must be in 1..{cfg.iters} (the checkpoint's iterations), not {iters}")
    state = ckpt["state_dict"]
    kept = {k: v.clone() for k, v in state.items() if not (k.startswith("stages.") and int(k.split(".")[1]) >= iters)}
    kept["iter_embed"] = state["iter_embed"][:iters].clone()
    # the same weights: the cut keeps its run's record (minus the validation figure, which was the I-th output's)
    meta = {k: v for k, v in ckpt["meta"].items() if k in TRAINING_RECORD}
    meta["truncated"] = {"from_iters": cfg.iters, "iters": iters}
    return {"config": {**ckpt["config"], "iters": iters}, "state_dict": kept, "meta": meta}
