"""`srefiner truncate-refiner` / `model.refiner.truncate`: the first N iterations of a trained refiner, exactly."""

from __future__ import annotations

import argparse
from dataclasses import asdict

import pytest
import torch

from model.harness import lineage_of, load_checkpoint, save_checkpoint
from model.refiner import commands
from model.refiner.config import RefinerConfig, refiner_config_from_dict
from model.refiner.network import SRefiner, build_from_checkpoint
from model.refiner.train import INPUTS
from model.refiner.truncate import truncated

META = {
    "epoch": 7,
    "step": 70,
    "best": 0.5,
    "train_config": {"lr": 1e-4},
    "lineage": [{"step": 3}],
    "train_state": {"optimizer": {}},
}


def _checkpoint(**kw) -> dict:
    torch.manual_seed(0)
    base = {"topology": "full_static", "context": True, "tt_attention": "edge_bias", "dropout": 0.0, "iters": 3}
    cfg = RefinerConfig(**{**base, "shared_iterations": False, **kw})
    net = SRefiner(cfg).eval()
    with torch.no_grad():  # distinct iteration embeddings, so a wrong row would change the output
        net.iter_embed.copy_(torch.randn_like(net.iter_embed))
    return {"config": asdict(cfg), "state_dict": net.state_dict(), "meta": dict(META)}


@pytest.mark.parametrize(
    ("keep", "kw"),
    [
        (1, {}),
        (2, {}),
        (1, {"topology": "full"}),  # the topology recomputed from the previous iteration's output
        (2, {"shared_iterations": True}),
        (2, {"segments": 3}),
        (1, {"scale_head": True, "loss_scale": True, "layers_per_iter": 2, "delta_frame": "path"}),
    ],
)
def test_a_cut_refiner_outputs_the_originals_first_iterations_bit_for_bit(real_inputs, keep, kw):
    ckpt = _checkpoint(**kw)
    full = SRefiner(refiner_config_from_dict(ckpt["config"])).eval()
    full.load_state_dict(ckpt["state_dict"])
    cut = truncated(ckpt, keep)
    net = SRefiner(refiner_config_from_dict(cut["config"])).eval()
    net.load_state_dict(cut["state_dict"])  # strict: no tensor missing or left over
    args = tuple(real_inputs[k] for k in INPUTS)
    with torch.no_grad():
        want, got = full(*args), net(*args)
    assert got.shape[0] == keep and cut["config"]["iters"] == keep
    torch.testing.assert_close(got, want[:keep], rtol=0, atol=0)
    assert (want[keep] - want[keep - 1]).abs().amax() > 0  # the dropped iteration did change the modes


def test_the_cut_keeps_the_training_record_and_says_what_was_cut():
    cut = truncated(_checkpoint(), 2)
    meta = cut["meta"]
    assert {k: meta[k] for k in ("epoch", "step", "train_config", "lineage")} == {
        k: META[k] for k in ("epoch", "step", "train_config", "lineage")
    }
    assert "best" not in meta and "train_state" not in meta  # the figure was the 3rd output's; no optimiser
    assert meta["truncated"] == {"from_iters": 3, "iters": 2}
    again = truncated(cut, 1)  # a cut of a cut names the original's iterations
    assert again["meta"]["truncated"] == {"from_iters": 3, "iters": 1}
    assert lineage_of(again)[-1]["truncated"] == {"from_iters": 3, "iters": 1}  # a fine-tune of it records the cut


@pytest.mark.parametrize("keep", [0, 4])
def test_impossible_cuts_are_refused(keep):
    with pytest.raises(ValueError, match="iters must be in 1..3"):
        truncated(_checkpoint(), keep)


def test_the_cli_writes_a_checkpoint_whose_export_metadata_names_the_cut(tmp_path):
    ckpt = _checkpoint()
    save_checkpoint(tmp_path / "r.pt", ckpt["config"], ckpt["state_dict"], ckpt["meta"])
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers())
    out = tmp_path / "cut.pt"
    common = ["truncate-refiner", "--checkpoint", str(tmp_path / "r.pt"), "--out", str(out), "--iters"]
    args = parser.parse_args([*common, "1"])
    assert args.func(args) == 0
    assert load_checkpoint(out)["config"]["iters"] == 1
    _, sidecar = build_from_checkpoint(out)
    assert sidecar["truncated"] == {"from_iters": 3, "iters": 1} and sidecar["refiner_config"]["iters"] == 1
    bad = parser.parse_args([*common, "5"])
    with pytest.raises(SystemExit, match="iters must be in 1..3"):
        bad.func(bad)


def test_a_fine_tune_of_a_cut_exports_its_whole_lineage(tmp_path):
    """The sidecar of a refiner trained from a cut of another names every earlier run, oldest first, and the cut."""
    cut = truncated(_checkpoint(), 1)
    cut["meta"]["train_config"] = {"lr": 1e-4, "out_dir": "runs/cut_from"}
    tuned = {**cut, "meta": {"train_config": {"lr": 5e-5, "epochs": 3}, "epoch": 3, "lineage": lineage_of(cut)}}
    _, sidecar = build_from_checkpoint(_saved(tmp_path / "tuned.pt", tuned))
    assert sidecar["training_run"] == {"lr": 5e-5, "epochs": 3} and "truncated" not in sidecar
    first, cut_run = sidecar["lineage"]  # META's own lineage entry, then the run that was cut
    assert first == {"run": None, "epoch": None} and "truncated" not in first
    assert cut_run == {"run": "runs/cut_from", "lr": 1e-4, "epoch": 7, "truncated": {"from_iters": 3, "iters": 1}}
    _, fresh = build_from_checkpoint(_saved(tmp_path / "fresh.pt", {**_checkpoint(), "meta": {"train_config": {}}}))
    assert "lineage" not in fresh  # a run from fresh weights has none


def _saved(path, ckpt: dict):
    save_checkpoint(path, ckpt["config"], ckpt["state_dict"], ckpt["meta"])
    return path
