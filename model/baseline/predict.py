"""`srefiner predict-cache`: the baseline's K joint modes for every scene of both splits."""

from __future__ import annotations

import argparse

import numpy as np
import torch
from tqdm import tqdm

from model.baseline.network import build_from_checkpoint
from model.baseline.train import run_model
from model.data.scene import collate
from model.refiner.data import save_predictions


@torch.no_grad()
def cache_predictions(args: argparse.Namespace) -> None:
    from model.data.dataset import SceneDataset
    from model.data.split import all_recordings

    torch.set_num_threads(args.threads)
    model, _ = build_from_checkpoint(args.checkpoint)
    for rec in tqdm(all_recordings(args.data_root), desc="predict-cache", unit="rec"):
        ds = SceneDataset(args.cache_dir, [rec], data_root=args.data_root)
        out: list[np.ndarray] = []
        windows = [ds.scene_id(j)[1] for j in range(len(ds))]
        for i in range(0, len(ds), 64):
            scenes = [ds[j] for j in range(i, min(i + 64, len(ds)))]
            modes, _ = run_model(model, collate(scenes))
            out.extend(modes[b, : s.num_agents].numpy() for b, s in enumerate(scenes))
        save_predictions(args.pred_dir, rec, out, windows)
