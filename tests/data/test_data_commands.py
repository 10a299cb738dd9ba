from pathlib import Path

import pytest
from helpers import SMALL_RECORDING

from tools.cli import main

RECORDING = SMALL_RECORDING


def test_preprocess_and_stats_cli(data_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """`srefiner data preprocess` then `stats` on a data root holding one real recording (symlinked)."""
    loc, name = RECORDING.split("/")
    root = tmp_path / "root"
    (root / "maps").mkdir(parents=True)
    (root / "recorded_trackfiles" / loc).mkdir(parents=True)
    (root / "maps" / f"{loc}.osm").symlink_to(data_root / "maps" / f"{loc}.osm")
    src = next((data_root / "recorded_trackfiles" / loc).glob(f"{name}.csv*"))
    (root / "recorded_trackfiles" / loc / src.name).symlink_to(src)
    cache = tmp_path / "cache"
    args = ["--data-root", str(root), "--cache-dir", str(cache), "--workers", "1"]
    assert main(["data", "preprocess", *args]) == 0
    assert (cache / "recordings" / f"{RECORDING}.npz").is_file() and (cache / "maps" / f"{loc}.npz").is_file()
    assert main(["data", "stats", *args]) == 0
    out = capsys.readouterr().out
    assert "all: 1 recordings" in out and "context agents min" in out
    assert "train: 1 recordings" in out and "val: 0 recordings, 0 scenes" in out
