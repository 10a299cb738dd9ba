"""`srefiner refiner-report` end to end: a refiner run folder scored on validation scenes, physics modes."""

from __future__ import annotations

import argparse
import json
import shutil

from helpers import SMALL_RECORDING

from model.harness import save_checkpoint
from model.refiner import report
from model.refiner.config import RefinerConfig, config_to_dict
from model.refiner.network import SRefiner

VAL_NAME = "DR_USA_Intersection_EP0/vehicle_tracks_003"  # a validation recording's name (model/data/split.py)


def test_report_scores_input_and_refined_modes(data_root, tmp_path):
    root = tmp_path / "root"  # the fixture's scenes under a validation recording's name
    shutil.copytree(data_root / "maps", root / "maps")
    src = next((data_root / "recorded_trackfiles").glob(f"{SMALL_RECORDING}.csv*"))
    dst = root / "recorded_trackfiles" / (VAL_NAME + "".join(src.suffixes))
    dst.parent.mkdir(parents=True)
    shutil.copy(src, dst)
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
            "--per-recording",
        ]
    )
    assert args.func(args) == 0
    report_json = json.loads(out.read_text())
    rows = report_json["rows"]
    assert report_json["per_recording"] == {VAL_NAME: rows}  # one recording: its rows are the whole report's
    assert VAL_NAME in out.with_suffix(".md").read_text()
    assert rows["input"]["scenes"] == 27 and rows[str(tmp_path / "run")]["scenes"] == 27
    assert rows[str(tmp_path / "run")]["minJointFDE"] > 0 and "fde_change" in rows[str(tmp_path / "run")]
    assert out.with_suffix(".md").is_file()
