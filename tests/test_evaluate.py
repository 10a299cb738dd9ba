"""`srefiner evaluate` end to end on one real recording through the shipped ONNX models, per forecaster; the
client commands on an arbitrary data root."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
from helpers import ARTIFACTS, SMALL_RECORDING

from tools import evaluate

RECORDING = SMALL_RECORDING


@pytest.fixture(scope="module")
def one_root(data_root, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("one_root")
    (root / "maps").symlink_to(data_root / "maps")
    loc, name = RECORDING.split("/")
    (root / "recorded_trackfiles" / loc).mkdir(parents=True)
    src = next((data_root / "recorded_trackfiles" / loc).glob(f"{name}.csv*"))
    (root / "recorded_trackfiles" / loc / src.name).symlink_to(src)
    return root


def _run(
    root: Path, tmp: Path, forecaster: str, model_dir: Path = ARTIFACTS, forecaster_dir: Path | None = None
) -> dict:
    out = tmp / f"{forecaster}.json"
    args = argparse.Namespace(
        data_root=root,
        cache_dir=tmp / "cache",
        report=out,
        predictions=None,
        model_dir=model_dir,
        forecaster_dir=forecaster_dir,
        forecaster=forecaster,
        no_history=False,
        batch_size=32,
        threads=1,
    )
    assert evaluate.main(args) == 0
    return json.loads(out.read_text())


def _dir_with(tmp: Path, name: str, model: str) -> Path:
    """A directory holding only the shipped `model`.onnx and its sidecar (links)."""
    d = tmp / name
    d.mkdir()
    for suffix in (".onnx", ".json"):
        (d / f"{model}{suffix}").symlink_to(ARTIFACTS / f"{model}{suffix}")
    return d


def test_forecasters_share_scenes_and_the_blind_baseline_is_worse(one_root, tmp_path):
    names = ("baseline", "baseline-no-history", "baseline-no-map", "physics")
    full, blind, mapless, physics = (_run(one_root, tmp_path, f) for f in names)
    assert full["scenes"] == blind["scenes"] == mapless["scenes"] == physics["scenes"] == 27  # every window
    assert blind["baseline"]["minJointFDE"] > 2 * full["baseline"]["minJointFDE"]  # no speed without history
    assert mapless["baseline"]["minJointFDE"] > 1.2 * full["baseline"]["minJointFDE"]  # no lanes to follow
    assert physics["models"]["baseline"] == "physics reference" and blind["forecaster"] == "baseline-no-history"
    assert mapless["forecaster"] == "baseline-no-map"
    for r in (full, blind, mapless, physics):
        assert set(r["refined"]) == {"minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper"}


def test_the_forecaster_can_come_from_another_directory(one_root, tmp_path):
    """--forecaster-dir: the modes from that directory's baseline, the refiner from --model-dir."""
    from tools.cli import build_parser, main

    argv = ["evaluate", "--report", "r.json", "--forecaster-dir", "fold0", "--model-dir", "ref"]
    parsed = build_parser(argv).parse_args(argv)
    assert parsed.forecaster_dir == Path("fold0") and parsed.model_dir == Path("ref")
    refiner_only = _dir_with(tmp_path, "refiner_only", "refiner")
    forecaster = _dir_with(tmp_path, "forecaster", "baseline")
    split = _run(one_root, tmp_path, "baseline", model_dir=refiner_only, forecaster_dir=forecaster)
    assert split["models"]["baseline"].startswith(str(forecaster)) and split["models"]["refiner"].startswith(
        str(refiner_only)
    )
    for name in ("baseline", "refiner"):  # the report names the files that ran, not only their paths
        sidecar = json.loads((ARTIFACTS / f"{name}.json").read_text())
        assert split["model_versions"][name] == {"version": sidecar["version"], "sha256": sidecar["sha256"]}
    together = _run(one_root, tmp_path, "baseline")
    assert split["baseline"] == together["baseline"] and split["refined"] == together["refined"]
    mapless = _run(one_root, tmp_path, "baseline-no-map", model_dir=refiner_only, forecaster_dir=forecaster)
    assert mapless["baseline"] == _run(one_root, tmp_path, "baseline-no-map")["baseline"]
    # refiner_only has no baseline: named in one line, before any data is read (this root does not exist)
    cli = ["evaluate", "--data-root", str(tmp_path / "no_such_root"), "--report", str(tmp_path / "r.json")]
    with pytest.raises(SystemExit, match="need .*baseline.onnx"):
        main([*cli, "--cache-dir", str(tmp_path / "cache"), "--model-dir", str(refiner_only)])
    with pytest.raises(SystemExit, match="--forecaster physics uses none"):
        _run(one_root, tmp_path, "physics", forecaster_dir=forecaster)
    assert _run(one_root, tmp_path, "physics")["model_versions"].keys() == {"refiner"}


def test_client_commands_take_scenes_from_whatever_root_they_get(one_root, tmp_path):
    """`srefiner loadtest/refine/predict --data-root DIR` without --recording: DIR's own recordings."""
    from tools.client_cli import load_scenes

    scenes = load_scenes(str(one_root), None, 3, str(tmp_path / "cache"))
    assert len(scenes) == 3 and {s.recording for s in scenes} == {RECORDING}
    empty = tmp_path / "empty"
    (empty / "recorded_trackfiles").mkdir(parents=True)
    from model.data.errors import DataError

    with pytest.raises(DataError, match="no recordings"):
        load_scenes(str(empty), None, 3, str(tmp_path / "cache"))


def test_each_degraded_forecaster_reads_what_its_name_says(real_scenes):
    """`forecaster_view`: what the baseline reads; the batch itself (the refiner's input) is left alone."""
    import numpy as np

    from model.data.scene import collate

    batch = collate(real_scenes[:3])
    assert evaluate.forecaster_view("baseline", batch) is batch
    mapless = evaluate.forecaster_view("baseline-no-map", batch)
    assert not mapless.lane_mask.any() and batch.lane_mask.any()
    np.testing.assert_array_equal(mapless.hist_mask, batch.hist_mask)
    blind = evaluate.forecaster_view("baseline-no-history", batch)
    assert not blind.hist_mask[..., :-1].any() and batch.hist_mask[..., :-1].any()
    np.testing.assert_array_equal(blind.lane_mask, batch.lane_mask)
    from model.data.scene import scene_view

    with pytest.raises(ValueError, match="view must be one of"):
        scene_view("no-lanes", batch)
