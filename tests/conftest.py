"""Shared fixtures: real scenes from the hermetic fixture (tests/fixtures: the first 30 s of one INTERACTION
recording and the part of its map those scenes can see, scripts/make_test_fixture.py), cached per session.

`data_root` is that fixture, so the default tier needs no ../shared; `shared_data_root` is the full data
(`$SREFINER_DATA_ROOT`, else ../shared/data/interaction), for the integration tests only: an error, not a skip,
when it is absent."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from model.data.interaction import default_data_root

# tests/helpers.py, importable as `helpers` from every test (import-mode=importlib puts no test folder on sys.path)
_spec = importlib.util.spec_from_file_location("helpers", Path(__file__).with_name("helpers.py"))
sys.modules["helpers"] = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sys.modules["helpers"])
SMALL_RECORDING = sys.modules["helpers"].SMALL_RECORDING


@pytest.fixture(scope="session")
def data_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hermetic fixture unpacked as a data root (recorded_trackfiles/ + maps/)."""
    helpers = sys.modules["helpers"]
    return helpers.unpack_fixture(helpers.FIXTURE_ROOT, tmp_path_factory.mktemp("fixture_data"))


@pytest.fixture(scope="session")
def shared_data_root() -> Path:
    """The full INTERACTION data (integration tests)."""
    root = default_data_root()
    if not (root / "recorded_trackfiles").is_dir():
        raise RuntimeError(f"INTERACTION data not found at {root}; set SREFINER_DATA_ROOT")
    return root


@pytest.fixture(scope="session")
def real_dataset(data_root, tmp_path_factory):
    from model.data.dataset import SceneDataset

    cache = tmp_path_factory.mktemp("scene_cache")
    return SceneDataset(cache, [SMALL_RECORDING], data_root=data_root)


@pytest.fixture(scope="session")
def real_scenes(real_dataset):
    """Eight real scenes with at least 3 context agents."""
    picked = [real_dataset[i] for i in range(len(real_dataset)) if real_dataset[i].num_agents >= 3]
    return picked[:8]
