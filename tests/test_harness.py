"""The shared training harness: the schedule, the one checkpoint schema and its weights-only loading."""

from __future__ import annotations

import math

import pytest
import torch

from model.harness import Dist, lineage_of, load_checkpoint, lr_factor, save_checkpoint, shard, shippable


def test_warmup_then_cosine_to_the_floor():
    assert lr_factor(0, 100, 10, 0.01) == pytest.approx(0.1)
    assert lr_factor(9, 100, 10, 0.01) == pytest.approx(1.0)
    assert lr_factor(10, 100, 10, 0.01) == pytest.approx(1.0)
    assert lr_factor(55, 100, 10, 0.01) == pytest.approx(0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * 0.5)))
    assert lr_factor(100, 100, 10, 0.01) == pytest.approx(0.01) == lr_factor(500, 100, 10, 0.01)


def test_shards_are_disjoint_and_equal_in_length():
    batches = list(range(7))
    parts = [shard(batches, Dist(rank=r, world=2)) for r in (0, 1)]
    assert parts == [[0, 2, 4], [1, 3, 5]] and shard(batches, Dist()) == batches


def test_checkpoint_round_trip_is_weights_only_and_shippable_drops_the_training_state(tmp_path):
    sd = {"w": torch.arange(3.0)}
    meta = {"epoch": 2, "step": 7, "lineage": [], "train_state": {"rng": torch.get_rng_state()}}
    save_checkpoint(tmp_path / "a.pt", {"width": 8}, sd, meta)
    ckpt = load_checkpoint(tmp_path / "a.pt")
    assert ckpt["config"] == {"width": 8} and torch.equal(ckpt["state_dict"]["w"], sd["w"])
    assert "train_state" not in shippable(ckpt)["meta"] and shippable(ckpt)["meta"]["step"] == 7
    assert lineage_of(ckpt)[-1]["step"] == 7
    assert not list(tmp_path.glob(".*tmp"))  # written atomically, no temporary left


class _Foreign:
    pass


def test_foreign_and_old_files_get_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "none.pt")
    torch.save({"model": {}, "config": {}}, tmp_path / "old.pt")  # the refiner's earlier schema
    with pytest.raises(ValueError, match="convert_checkpoints.py"):
        load_checkpoint(tmp_path / "old.pt")
    torch.save({"config": {}, "state_dict": {}, "meta": _Foreign()}, tmp_path / "code.pt")
    with pytest.raises(ValueError, match="not a checkpoint of this project"):  # the weights-only unpickler refuses
        load_checkpoint(tmp_path / "code.pt")


def test_earlier_checkpoints_convert_with_their_weights_unchanged(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "convert_checkpoints.py"
    spec = importlib.util.spec_from_file_location("convert_checkpoints", path)
    convert = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(convert)
    w = {"w": torch.ones(2)}
    torch.save({"model": w, "config": {"dim": 64}}, tmp_path / "best.pt")  # refiner best.pt
    torch.save(
        {"config": {"width": 8}, "state_dict": w, "epoch": 3, "best_fde": 0.9, "lineage": [{"step": 1}]},
        tmp_path / "baseline.pt",
    )
    assert convert.main([str(tmp_path / "best.pt"), str(tmp_path / "baseline.pt")]) == 0
    ref, base = load_checkpoint(tmp_path / "best.pt"), load_checkpoint(tmp_path / "baseline.pt")
    assert ref["config"] == {"dim": 64} and torch.equal(ref["state_dict"]["w"], w["w"])
    assert base["meta"] == {"lineage": [{"step": 1}], "epoch": 3, "best": 0.9} and base["config"] == {"width": 8}
    assert convert.main([str(tmp_path / "best.pt")]) == 0  # already converted: left alone
