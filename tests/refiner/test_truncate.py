"""`srefiner truncate-refiner` / `model.refiner.truncate`: the first N iterations of a trained refiner, exactly."""

from __future__ import annotations

import argparse
from dataclasses import asdict

import pytest
import torch

from model.harness import load_checkpoint, save_checkpoint
from model.refiner import commands
from model.refiner.config import RefinerConfig, refiner_config_from_dict
from model.refiner.network import SRefiner
from model.refiner.train import INPUTS
from model.refiner.truncate import truncated


def _checkpoint(**kw) -> dict:
    torch.manual_seed(0)
    base = {"topology": "full_static", "context": True, "tt_attention": "edge_bias", "dropout": 0.0, "iters": 3}
    cfg = RefinerConfig(**{**base, "shared_iterations": False, **kw})
    net = SRefiner(cfg).eval()
    with torch.no_grad():  # distinct iteration embeddings, so a wrong row would change the output
        net.iter_embed.copy_(torch.randn_like(net.iter_embed))
    meta = {"epoch": 7, "best": 0.5, "train_config": {"lr": 1e-4}}
    return {"config": asdict(cfg), "state_dict": net.state_dict(), "meta": meta}


@pytest.mark.parametrize("keep", [1, 2])
def test_a_cut_refiner_outputs_the_originals_first_iterations_bit_for_bit(real_inputs, keep):
    ckpt = _checkpoint()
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
    assert cut["meta"]["truncated"] == {"from_iters": 3, "iters": keep}
    assert cut["meta"]["epoch"] == 7 and cut["meta"]["train_config"] == {"lr": 1e-4}  # the run's record is kept
    assert "best" not in cut["meta"]  # the original's validation figure was its last iteration's


@pytest.mark.parametrize(("keep", "kw"), [(0, {}), (4, {}), (1, {"shared_iterations": True}), (1, {"segments": 3})])
def test_impossible_cuts_are_refused(keep, kw):
    with pytest.raises(ValueError, match="iters must be|can be cut"):
        truncated(_checkpoint(**kw), keep)


def test_the_cli_writes_a_loadable_checkpoint_and_refuses_a_bad_one(tmp_path):
    ckpt = _checkpoint()
    save_checkpoint(tmp_path / "r.pt", ckpt["config"], ckpt["state_dict"], ckpt["meta"])
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers())
    out = tmp_path / "cut.pt"
    common = ["truncate-refiner", "--checkpoint", str(tmp_path / "r.pt"), "--out", str(out), "--iters"]
    args = parser.parse_args([*common, "1"])
    assert args.func(args) == 0
    assert load_checkpoint(out)["config"]["iters"] == 1
    bad = parser.parse_args([*common, "5"])
    with pytest.raises(SystemExit, match="iters must be in 1..3"):
        bad.func(bad)
