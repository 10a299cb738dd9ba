"""Fixtures for the scene-pipeline tests: the real INTERACTION / AV2 data (an error, not a skip, when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import SMALL_RECORDING

from model.data.interaction import default_data_root


@pytest.fixture(scope="session")
def av2_dir() -> Path:
    d = default_data_root().parent / "av2" / "0a1e6f0a-1817-4a98-b02e-db8c9327d151"
    if not d.is_dir():
        raise RuntimeError(f"AV2 scenario not found at {d}")
    return d


@pytest.fixture(scope="session")
def small_cache(data_root: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache holding only SMALL_RECORDING and its map."""
    from model.data.cache import preprocess

    cache = tmp_path_factory.mktemp("cache")
    preprocess(data_root, cache, [SMALL_RECORDING], workers=1)
    return cache
