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


def _run(root: Path, tmp: Path, forecaster: str) -> dict:
    out = tmp / f"{forecaster}.json"
    args = argparse.Namespace(
        data_root=root,
        cache_dir=tmp / "cache",
        report=out,
        predictions=None,
        model_dir=ARTIFACTS,
        forecaster=forecaster,
        no_history=False,
        batch_size=32,
        threads=1,
    )
    assert evaluate.main(args) == 0
    return json.loads(out.read_text())


def test_forecasters_share_scenes_and_the_blind_baseline_is_worse(one_root, tmp_path):
    full, blind, physics = (_run(one_root, tmp_path, f) for f in ("baseline", "baseline-no-history", "physics"))
    assert full["scenes"] == blind["scenes"] == physics["scenes"] == 27  # every window of the fixture
    assert blind["baseline"]["minJointFDE"] > 2 * full["baseline"]["minJointFDE"]  # no speed without history
    assert physics["models"]["baseline"] == "physics reference" and blind["forecaster"] == "baseline-no-history"
    for r in (full, blind, physics):
        assert set(r["refined"]) == {"minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper"}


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
