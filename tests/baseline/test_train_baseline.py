"""Baseline trainer: resume restores the exact state, --init-from starts from weights with a fresh schedule."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from model.baseline.average import average_checkpoints, average_state_dicts
from model.baseline.commands import init_config
from model.baseline.network import BaselineConfig
from model.baseline.train import TrainConfig, Trainer

SMALL = BaselineConfig(width=32, heads=4, enc_layers=1, dec_layers=1)
BATCHES = [np.array([0, 1]), np.array([2, 3])]


def _weights(trainer: Trainer) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in trainer.model.state_dict().items()}


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def trained(real_dataset, tmp_path_factory):
    cfg = TrainConfig(epochs=1, batch_size=2, threads=1, warmup_steps=1, model=SMALL)
    out = tmp_path_factory.mktemp("baseline_run")
    trainer = Trainer(cfg, out, steps_per_epoch=len(BATCHES))
    before = _weights(trainer)
    trainer.train_epoch(real_dataset, BATCHES, skip=0)
    trainer.save("last")
    assert not _same(before, _weights(trainer)), "two optimiser steps must change the weights"
    return cfg, out, trainer


def test_resume_restores_weights_and_step(trained):
    cfg, out, trainer = trained
    resumed = Trainer(cfg, out, steps_per_epoch=len(BATCHES))
    assert resumed.resume()
    assert resumed.step == trainer.step == 2
    assert _same(_weights(resumed), _weights(trainer))


def test_init_from_takes_weights_and_config_but_not_the_schedule(trained, tmp_path):
    cfg, out, trainer = trained
    model_cfg = init_config(out / "last.pt")
    assert model_cfg == SMALL
    fresh = Trainer(replace(cfg, init_from=str(out / "last.pt"), model=model_cfg), tmp_path, len(BATCHES))
    assert fresh.step == 0 and fresh.epoch == 0
    assert _same(_weights(fresh), _weights(trainer))
    assert [run["step"] for run in fresh.state()["lineage"]] == [2], "the run it started from is recorded"


def test_init_from_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(SystemExit, match="no such checkpoint"):
        init_config(tmp_path / "nope.pt")
    torch.save({"weights": {}}, tmp_path / "foreign.pt")
    with pytest.raises(SystemExit, match="not a baseline checkpoint"):
        init_config(tmp_path / "foreign.pt")


def test_average_is_the_elementwise_mean_and_keeps_the_metadata(trained, tmp_path):
    cfg, out, trainer = trained
    start = Trainer(cfg, tmp_path / "start", len(BATCHES))  # same seed: the weights before training
    start.save_weights(tmp_path / "epoch_0.pt")
    trainer.save_weights(tmp_path / "epoch_1.pt")
    avg = average_checkpoints([tmp_path / "epoch_0.pt", tmp_path / "epoch_1.pt"], meta_from=out / "last.pt")
    a, b = start.model.state_dict(), trainer.model.state_dict()
    for k, v in avg["state_dict"].items():
        torch.testing.assert_close(v, (a[k] + b[k]) / 2)
    assert avg["averaged_epochs"] == [0, 0] and avg["step"] == 2 and "optimizer" not in avg


def test_average_refuses_different_networks():
    x = {"w": torch.ones(2)}
    with pytest.raises(ValueError, match="different parameters"):
        average_state_dicts([x, {"v": torch.ones(2)}])
    with pytest.raises(ValueError, match="nothing"):
        average_state_dicts([])
