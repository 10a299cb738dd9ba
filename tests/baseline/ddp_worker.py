"""torchrun worker for test_train_baseline.py: one DDP epoch of the baseline on real scenes, then dump this
rank's parameters.

Usage: torchrun --nproc_per_node 2 tests/baseline/ddp_worker.py CACHE_DIR RECORDING OUT_DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from model.baseline.network import BaselineConfig
from model.baseline.train import TrainConfig, trainer
from model.cli_args import take
from model.data.dataset import SceneDataset
from model.harness import close_distributed, init_distributed


def main(cache_dir: str, recording: str, out_dir: str) -> None:
    torch.set_num_threads(1)
    model = BaselineConfig(width=32, heads=4, enc_layers=1, dec_layers=1)
    cfg = TrainConfig(epochs=1, batch_size=2, warmup_steps=1, ckpt_every_steps=0, num_threads=1, model=model)
    d = init_distributed()
    h = trainer(cfg, Path(out_dir), take(SceneDataset(Path(cache_dir), [recording]), 8), None, d)
    initial = [p.detach().clone() for p in h.task.net.parameters()]
    h.train_epoch()
    final = [p.detach() for p in h.task.net.parameters()]
    torch.save({"initial": initial, "final": final, "steps": h.step}, Path(out_dir) / f"rank{d.rank}.pt")
    close_distributed(d)


if __name__ == "__main__":
    main(*sys.argv[1:4])
