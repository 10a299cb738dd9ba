"""Cross-fitting folds: whole recordings, every location in every fold, deterministic, clear errors."""

from __future__ import annotations

import pytest

from model.baseline.crossfit import fold_split, location
from model.data.split import VALIDATION, train_recordings


@pytest.fixture(scope="module")
def recordings(shared_data_root):
    return train_recordings(shared_data_root)


@pytest.mark.integration
@pytest.mark.parametrize("k", [2, 3])
def test_folds_partition_the_training_recordings_and_hold_every_location(recordings, k):
    folds = fold_split(recordings, k)
    flat = [r for f in folds for r in f]
    assert sorted(flat) == sorted(recordings) and len(flat) == len(set(flat))  # a partition of whole recordings
    assert not set(flat) & set(VALIDATION)
    locations = {location(r) for r in recordings}
    assert len(locations) == 8
    for f in folds:
        assert {location(r) for r in f} == locations  # the smallest location has 3 training recordings
    sizes = [len(f) for f in folds]
    assert max(sizes) - min(sizes) <= 1


def test_folds_do_not_depend_on_the_order_of_the_input():
    recs = [f"{loc}/vehicle_tracks_{i:03d}" for loc in ("A", "B", "C") for i in range(5)]
    assert fold_split(recs, 2) == fold_split(list(reversed(recs)), 2)
    assert fold_split(recs, 2) != fold_split(recs, 3)


def test_a_location_with_fewer_recordings_than_folds_is_spread_not_dropped():
    recs = ["A/r0", "A/r1", "A/r2", "A/r3", "B/r0"]
    folds = fold_split(recs, 4)
    assert sorted(r for f in folds for r in f) == recs
    assert sum("B/r0" in f for f in folds) == 1


@pytest.mark.parametrize(("recs", "k", "match"), [(["A/r0", "A/r1"], 1, "at least 2"), (["A/r0"], 2, "cannot fill")])
def test_bad_fold_counts_are_refused(recs, k, match):
    with pytest.raises(ValueError, match=match):
        fold_split(recs, k)


def test_crossfit_end_to_end_on_two_locations_of_fixture_scenes(data_root, tmp_path, capsys):
    """k = 2 fold baselines (tiny), each predicting the recordings it never saw; the summary names both."""
    import json
    import shutil

    from helpers import SMALL_RECORDING

    from tools.cli import main

    src = next((data_root / "recorded_trackfiles").glob(f"{SMALL_RECORDING}.csv*"))
    root = tmp_path / "root"
    for loc in ("DR_USA_Intersection_EP0", "DR_USA_Intersection_EP1"):  # the same slice under 2 x 2 names
        (root / "recorded_trackfiles" / loc).mkdir(parents=True)
        for i in range(2):
            shutil.copy(src, root / "recorded_trackfiles" / loc / f"vehicle_tracks_00{i}.csv.gz")
        (root / "maps").mkdir(exist_ok=True)
        shutil.copy(next((data_root / "maps").glob("*.osm")), root / "maps" / f"{loc}.osm")
    out, pred = tmp_path / "run", tmp_path / "pred"
    argv = [
        "crossfit",
        "--data-root",
        str(root),
        "--cache-dir",
        str(tmp_path / "cache"),
        "--folds",
        "2",
        "--epochs",
        "1",
        "--max-train-scenes",
        "4",
        "--set",
        "width=16",
        "--set",
        "heads=2",
        "--set",
        "keep_epochs=0",
        "--num-threads",
        "1",
        "--out",
        str(out),
        "--pred-dir",
        str(pred),
    ]
    assert main(argv) == 0
    summary = json.loads((out / "crossfit.json").read_text())
    held = [set(f["held_out_recordings"]) for f in summary["folds"]]
    assert len(held) == 2 and not held[0] & held[1] and all(len(h) == 2 for h in held)
    assert all(f["held_out"]["scenes"] == 54 and f["epochs"] == 1 for f in summary["folds"])
    assert sorted(p.name for p in pred.rglob("*.npz")) == [
        "vehicle_tracks_000.npz",
        "vehicle_tracks_000.npz",
        "vehicle_tracks_001.npz",
        "vehicle_tracks_001.npz",
    ]

    # the same folds predicted again from checkpoints, one fold per call and out of order (as each fold baseline
    # finishes): every call predicts only its fold and records it; the held-out figures match the training run's
    ckpts = tmp_path / "ckpts"
    ckpts.mkdir()
    shutil.copy(out / "folds.json", ckpts / "folds.json")
    for f in range(2):
        shutil.copy(out / f"fold_{f}" / "last.pt", ckpts / f"fold_{f}.pt")
    again = tmp_path / "pred_again"
    base = [a for a in argv if a not in ("--out", str(out), "--pred-dir", str(pred))]
    base += ["--from-checkpoints", str(ckpts), "--pred-dir", str(again)]
    capsys.readouterr()
    assert main([*base, "--fold", "1"]) == 0
    assert "folds [0] not predicted" in capsys.readouterr().out  # no validation modes yet
    assert sorted(p.name for p in again.glob("fold_*.json")) == ["fold_1.json"]
    assert sorted(str(p.relative_to(again)) for p in again.rglob("*.npz")) == sorted(
        f"{r}.npz" for r in summary["folds"][1]["held_out_recordings"]
    )
    assert main([*base, "--fold", "0"]) == 0
    assert '{"validation": ' in capsys.readouterr().out  # the run that completes the folds writes them
    assert sorted(p.relative_to(again) for p in again.rglob("*.npz")) == sorted(
        p.relative_to(pred) for p in pred.rglob("*.npz")
    )
    for f in range(2):
        record = json.loads((again / f"fold_{f}.json").read_text())
        assert record["checkpoint"] == str(ckpts / f"fold_{f}.pt")
        assert record["held_out"] == pytest.approx(summary["folds"][f]["held_out"])
    with pytest.raises(SystemExit, match="has folds 0..1"):
        main([*base, "--fold", "2"])
