"""The hermetic fixture (tests/fixtures, scripts/make_test_fixture.py) is a faithful slice of the full data."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from helpers import FIXTURE_ROOT, SMALL_RECORDING

ROOT = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("make_test_fixture", ROOT / "scripts" / "make_test_fixture.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_fixture_is_small():
    sizes = [f.stat().st_size for f in FIXTURE_ROOT.rglob("*") if f.is_file()]
    assert len(sizes) == 2 and sum(sizes) < 40_000


@pytest.mark.integration
def test_fixture_scenes_equal_the_full_data_scenes(shared_data_root, data_root):
    script = _script()
    n = script.check_same_scenes(shared_data_root, data_root, SMALL_RECORDING, script.FRAMES)
    assert n == 27
