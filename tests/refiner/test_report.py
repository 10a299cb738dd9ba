"""`srefiner refiner-report` end to end: a refiner run folder scored on validation scenes, physics modes."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import pytest
from helpers import SMALL_RECORDING

from model.harness import save_checkpoint
from model.refiner import report
from model.refiner.config import RefinerConfig, config_to_dict
from model.refiner.network import SRefiner

VAL_NAME = "DR_USA_Intersection_EP0/vehicle_tracks_003"  # a validation recording's name (model/data/split.py)
OTHER_VAL_NAME = "DR_USA_Intersection_GL/vehicle_tracks_007"  # another one, at another location


def _val_root(data_root: Path, tmp_path: Path, names: tuple[str, ...]) -> Path:
    """A data root holding the fixture's recording under validation recordings' names (each location's map is
    the fixture's)."""
    root = tmp_path / "root"
    src = next((data_root / "recorded_trackfiles").glob(f"{SMALL_RECORDING}.csv*"))
    osm = next((data_root / "maps").glob("*.osm*"))
    for name in names:
        dst = root / "recorded_trackfiles" / (name + "".join(src.suffixes))
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, dst)
        (root / "maps").mkdir(exist_ok=True)
        shutil.copy(osm, root / "maps" / (name.split("/")[0] + "".join(osm.suffixes)))
    return root


def _run_report(tmp_path: Path, root: Path, *extra: str) -> Path:
    """`srefiner refiner-report` of one small untrained refiner on the physics modes; returns the JSON path."""
    cfg = RefinerConfig(dim=16, heads=2, context=True)
    net = SRefiner(cfg)
    save_checkpoint(tmp_path / "run" / "best.pt", config_to_dict(cfg), net.state_dict(), {"epoch": 1})
    parser = argparse.ArgumentParser()
    report.register(parser.add_subparsers())
    out = tmp_path / "report.json"
    args = parser.parse_args(
        [
            "refiner-report",
            "--runs",
            str(tmp_path / "run"),
            "--forecaster",
            "physics",
            "--data-root",
            str(root),
            "--cache-dir",
            str(tmp_path / "cache"),
            "--threads",
            "1",
            "--out",
            str(out),
            *extra,
        ]
    )
    assert args.func(args) == 0
    return out


def test_report_scores_input_and_refined_modes(data_root, tmp_path):
    out = _run_report(tmp_path, _val_root(data_root, tmp_path, (VAL_NAME,)))
    report_json = json.loads(out.read_text())
    rows = report_json["rows"]
    assert "per_recording" not in report_json
    assert rows["input"]["scenes"] == 27 and rows[str(tmp_path / "run")]["scenes"] == 27
    assert rows[str(tmp_path / "run")]["minJointFDE"] > 0 and "fde_change" in rows[str(tmp_path / "run")]
    assert out.with_suffix(".md").is_file()


def test_report_per_recording_keeps_recordings_apart(data_root, tmp_path):
    names = (VAL_NAME, OTHER_VAL_NAME)
    out = _run_report(tmp_path, _val_root(data_root, tmp_path, names), "--per-recording", "--batch-size", "5")
    report_json = json.loads(out.read_text())
    per_rec, rows = report_json["per_recording"], report_json["rows"]
    assert sorted(per_rec) == sorted(names)
    run = str(tmp_path / "run")
    for name in names:  # the same scenes under two names: the same scores, half of the whole each
        assert per_rec[name]["input"]["scenes"] == 27 and per_rec[name][run]["scenes"] == 27
        assert per_rec[name]["input"]["minJointFDE"] == pytest.approx(rows["input"]["minJointFDE"], rel=1e-9)
        assert per_rec[name][run]["minJointFDE"] == pytest.approx(rows[run]["minJointFDE"], rel=1e-6)
    assert rows["input"]["scenes"] == 54
    table = out.with_suffix(".md").read_text()
    assert all(name in table for name in names) and "FDE change" in table
