"""torchrun worker for test_train.py::test_torchrun_ddp_replicas_stay_identical: a few DDP steps on real scenes,
then dump this rank's parameters.

Usage: torchrun --nproc_per_node 2 tests/refiner/ddp_worker.py CACHE_DIR RECORDING OUT_DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch
import torch.distributed as dist

from model.data.dataset import SceneDataset
from model.harness import init_distributed
from model.refiner.config import RefinerConfig, TrainConfig
from model.refiner.train import trainer as make_trainer


def main(cache_dir: str, recording: str, out_dir: str) -> None:
    torch.set_num_threads(1)
    cfg = TrainConfig(
        model=RefinerConfig(dropout=0.1),
        cache_dir=cache_dir,
        pred_dir=str(Path(out_dir) / "no_predictions"),
        out_dir=out_dir,
        epochs=1,
        batch_size=2,
        warmup_steps=1,
        lr=1e-3,
        ckpt_every_steps=0,
        max_train_scenes=8,
        fallback_modes="physics",
    )
    d = init_distributed()
    trainer = make_trainer(cfg, d, SceneDataset(Path(cache_dir), [recording]), None)
    initial = [p.detach().clone() for p in trainer.task.net.parameters()]
    stats = trainer.train_epoch()
    params = [p.detach() for p in trainer.task.net.parameters()]
    torch.save(
        {"initial": initial, "final": params, "steps": trainer.step, **stats},
        Path(out_dir) / f"rank{d.rank}.pt",
    )
    dist.destroy_process_group()


if __name__ == "__main__":
    main(*sys.argv[1:4])
