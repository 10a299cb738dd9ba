"""`srefiner predict-cache`: the baseline's K joint modes for every scene of both splits."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from model.baseline.network import build_from_checkpoint
from model.baseline.train import run_model
from model.data.scene import collate, scene_view
from model.refiner.data import save_predictions


def cache_predictions(args: argparse.Namespace) -> None:
    from model.data.split import all_recordings

    torch.set_num_threads(args.threads)
    recordings = all_recordings(args.data_root)
    predict_recordings(args.checkpoint, recordings, args, args.pred_dir, args.embeddings, args.view)


@torch.no_grad()
def predict_recordings(
    checkpoint: Path,
    recordings: list[str],
    args: argparse.Namespace,
    pred_dir: Path,
    embeddings: bool = False,
    view: str = "full",
) -> dict[str, float]:
    """Write `pred_dir/<recording>.npz` with the K joint modes of `checkpoint` for every scene of `recordings`
    (and its per-mode embeddings with `embeddings`), the baseline reading each scene's `view` (scene.VIEWS).

    Returns the minJoint* metrics of those modes over all the scenes.
    """
    from model.data.dataset import SceneDataset
    from model.metrics import Accumulator, score_batch

    model, _ = build_from_checkpoint(checkpoint)
    acc = Accumulator()
    for rec in tqdm(recordings, desc="predict-cache", unit="rec"):
        ds = SceneDataset(args.cache_dir, [rec], data_root=args.data_root)
        out: list[np.ndarray] = []
        embeds: list[np.ndarray] | None = [] if embeddings else None
        windows = [ds.scene_id(j)[1] for j in range(len(ds))]
        for i in range(0, len(ds), 64):
            scenes = [ds[j] for j in range(i, min(i + 64, len(ds)))]
            batch = collate(scenes)
            modes, _, emb = run_model(model, scene_view(view, batch), with_embeddings=True)
            score_batch(acc, modes.numpy(), batch)
            out.extend(modes[b, : s.num_agents].numpy() for b, s in enumerate(scenes))
            if embeds is not None:
                embeds.extend(emb[b, : s.num_agents].numpy() for b, s in enumerate(scenes))
        save_predictions(pred_dir, rec, out, windows, embeds)
    return acc.result()
