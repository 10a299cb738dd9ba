"""Baseline training on the harness: resume restores the exact state, --init-from starts from weights with a
fresh schedule, the config file plus overrides make the run, every checkpoint has the one schema."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest
import torch

from model.baseline.average import average_checkpoints, average_state_dicts
from model.baseline.network import BaselineConfig
from model.baseline.train import DEFAULT_CONFIG, TrainConfig, load_config, network_config_of, trainer
from model.cli_args import take
from model.harness import Harness, load_checkpoint

SMALL = BaselineConfig(width=32, heads=4, enc_layers=1, dec_layers=1)


def _weights(h: Harness) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in h.task.net.state_dict().items()}


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def four(real_dataset):
    return take(real_dataset, 4)  # two batches of two scenes


@pytest.fixture(scope="module")
def trained(four, tmp_path_factory):
    cfg = TrainConfig(epochs=1, batch_size=2, num_threads=1, warmup_steps=1, model=SMALL)
    out = tmp_path_factory.mktemp("baseline_run")
    h = trainer(cfg, out, four, four)
    before = _weights(h)
    h.train_epoch()
    h.save()
    assert not _same(before, _weights(h)), "two optimiser steps must change the weights"
    return cfg, out, h


def test_resume_restores_weights_and_step(trained, four):
    cfg, out, h = trained
    resumed = trainer(cfg, out, four, four)
    assert resumed.resume()
    assert resumed.step == h.step == 2 and resumed.batch_in_epoch == 2
    assert _same(_weights(resumed), _weights(h))
    assert resumed.sched.get_last_lr() == h.sched.get_last_lr()


def test_checkpoints_have_the_one_schema_and_load_weights_only(trained):
    cfg, out, h = trained
    ckpt = load_checkpoint(out / "last.pt")
    assert ckpt["config"] == asdict(SMALL) and ckpt["meta"]["train_config"]["batch_size"] == 2
    assert {"optimizer", "scheduler", "rng", "batch_in_epoch"} <= set(ckpt["meta"]["train_state"])


def test_init_from_takes_weights_and_config_but_not_the_schedule(trained, four, tmp_path):
    cfg, out, h = trained
    assert network_config_of(out / "last.pt") == SMALL
    fresh_cfg = load_config(DEFAULT_CONFIG, init_from=str(out / "last.pt"), epochs=1, batch_size=2)
    assert fresh_cfg.model == SMALL  # the checkpoint's network, not the file's
    fresh = trainer(fresh_cfg, tmp_path, four, four)
    assert fresh.step == 0 and fresh.epoch == 0
    assert _same(_weights(fresh), _weights(h))
    assert [run["step"] for run in fresh.lineage] == [2], "the run it started from is recorded"
    with pytest.raises(ValueError, match="cannot also set"):
        load_config(DEFAULT_CONFIG, init_from=str(out / "last.pt"), width=64)


def test_init_from_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(SystemExit, match="no such checkpoint"):
        network_config_of(tmp_path / "nope.pt")
    torch.save({"weights": {}}, tmp_path / "foreign.pt")
    with pytest.raises(SystemExit, match=r"not a \{config, state_dict, meta\} checkpoint"):
        network_config_of(tmp_path / "foreign.pt")


def test_the_config_file_is_the_default_recipe_and_overrides_are_checked():
    assert load_config(DEFAULT_CONFIG) == TrainConfig()  # the file states the dataclass defaults
    assert json.loads(DEFAULT_CONFIG.read_text())["model"]["width"] == BaselineConfig().width
    cfg = load_config(DEFAULT_CONFIG, final_reg_weight=1.0, width=64, epochs=None)
    assert cfg.final_reg_weight == 1.0 and cfg.model.width == 64 and cfg.epochs == TrainConfig().epochs
    with pytest.raises(ValueError, match="unknown"):
        load_config(DEFAULT_CONFIG, widht=64)


def test_average_is_the_elementwise_mean_and_keeps_the_metadata(trained, four, tmp_path):
    cfg, out, h = trained
    start = trainer(cfg, tmp_path / "start", four, four)  # same seed: the weights before training
    start.save("epoch_0.pt", training=False)
    h.save("epoch_1.pt", training=False)
    avg = average_checkpoints([tmp_path / "start" / "epoch_0.pt", out / "epoch_1.pt"], meta_from=out / "last.pt")
    a, b = start.task.net.state_dict(), h.task.net.state_dict()
    for k, v in avg["state_dict"].items():
        torch.testing.assert_close(v, (a[k] + b[k]) / 2)
    assert avg["meta"]["averaged_epochs"] == [0, 0] and avg["meta"]["step"] == 2
    assert "train_state" not in avg["meta"]


def test_average_refuses_different_networks():
    x = {"w": torch.ones(2)}
    with pytest.raises(ValueError, match="different parameters"):
        average_state_dicts([x, {"v": torch.ones(2)}])
    with pytest.raises(ValueError, match="nothing"):
        average_state_dicts([])


def test_fit_writes_best_last_epoch_weights_and_the_shippable_checkpoint(four, tmp_path):
    from model.baseline.train import fit

    cfg = TrainConfig(epochs=2, batch_size=2, num_threads=1, warmup_steps=1, keep_epochs=1, model=SMALL)
    shipped = fit(cfg, tmp_path, four, four, ["A/r0"], resume=False)
    assert sorted(p.name for p in tmp_path.glob("*.pt")) == ["baseline.pt", "best.pt", "epoch_2.pt", "last.pt"]
    ckpt = load_checkpoint(shipped)
    assert "train_state" not in ckpt["meta"] and ckpt["meta"]["val_recordings"] == ["A/r0"]
    log = [json.loads(line) for line in (tmp_path / "log.jsonl").read_text().splitlines()]
    epochs = [r for r in log if r.get("kind") == "epoch"]
    assert [r["epoch"] for r in epochs] == [1, 2]
    best = min(epochs, key=lambda r: r["minJointFDE"])
    assert ckpt["meta"]["epoch"] == best["epoch"] and ckpt["meta"]["val_metrics"]["scenes"] == 4
    assert ckpt["meta"]["val_metrics"]["minJointFDE"] == best["minJointFDE"]
    fit(cfg, tmp_path, four, four, ["A/r0"], resume=True)  # nothing left: resumes at the end, trains nothing
    assert load_checkpoint(tmp_path / "last.pt")["meta"]["step"] == 4
    assert (tmp_path / "log.jsonl").read_text().count('"kind": "epoch"') == 2


@pytest.mark.integration
def test_torchrun_ddp_replicas_stay_identical(data_root, tmp_path):
    """Two processes (gloo): the baseline, whose lane node keys get no gradient in some steps, trains in DDP."""
    from pathlib import Path

    from helpers import SMALL_RECORDING, assert_replicas_identical_and_trained, torchrun_replicas

    from model.data.dataset import SceneDataset

    cache = tmp_path / "cache"
    SceneDataset(cache, [SMALL_RECORDING], data_root=data_root)  # built here, read by both workers
    worker = Path(__file__).resolve().parent / "ddp_worker.py"
    assert_replicas_identical_and_trained(torchrun_replicas(worker, cache, tmp_path), steps=2)
