from pathlib import Path

import pandas as pd
import pytest

from model.data.errors import DataError
from model.data.interaction import COLUMNS, find_recordings, load_lane_set, read_tracks


def _write(tmp_path: Path, rows: list[tuple], name: str = "vehicle_tracks_000.csv", drop: str = "") -> Path:
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    if drop:
        df = df.drop(columns=[drop])
    path = tmp_path / name
    df.to_csv(path, index=False)
    return path


def _row(track: int, frame: int, x: float = 1.0) -> tuple:
    return (track, frame, frame * 100, "car", x, 2.0, 0.0, 0.0, 0.1, 4.0, 1.8)


def test_valid_file_reads(tmp_path: Path) -> None:
    df = read_tracks(_write(tmp_path, [_row(1, 1), _row(1, 2), _row(2, 1)]))
    assert len(df) == 3


def test_gzip_file_reads(tmp_path: Path) -> None:
    df = pd.DataFrame([_row(1, 1), _row(1, 2)], columns=list(COLUMNS))
    path = tmp_path / "vehicle_tracks_000.csv.gz"
    df.to_csv(path, index=False)
    assert len(read_tracks(path)) == 2


def test_missing_column(tmp_path: Path) -> None:
    path = _write(tmp_path, [_row(1, 1)], drop="psi_rad")
    with pytest.raises(DataError, match=r"vehicle_tracks_000\.csv: missing column.*psi_rad"):
        read_tracks(path)


def test_nan_coordinate(tmp_path: Path) -> None:
    path = _write(tmp_path, [_row(1, 1), _row(1, 2, x=float("nan"))])
    with pytest.raises(DataError, match=r"vehicle_tracks_000\.csv: NaN coordinate for track 1 at frame 2"):
        read_tracks(path)


def test_non_monotonic_frames(tmp_path: Path) -> None:
    path = _write(tmp_path, [_row(1, 1), _row(1, 3), _row(1, 2)])
    with pytest.raises(DataError, match=r"vehicle_tracks_000\.csv: non-monotonic or duplicate frame 2"):
        read_tracks(path)


def test_duplicate_frames(tmp_path: Path) -> None:
    path = _write(tmp_path, [_row(1, 1), _row(1, 2), _row(1, 2)])
    with pytest.raises(DataError, match=r"duplicate frame 2 in track 1"):
        read_tracks(path)


def test_map_that_does_not_load(tmp_path: Path) -> None:
    bad = tmp_path / "X.osm"
    bad.write_text("this is not an osm file")
    with pytest.raises(DataError, match=r"X\.osm: map does not load"):
        load_lane_set(bad)
    empty = tmp_path / "E.osm"
    empty.write_text("<?xml version='1.0'?><osm version='0.6'></osm>")
    with pytest.raises(DataError, match=r"E\.osm: map does not load \(no lanelets\)"):
        load_lane_set(empty)


def test_recording_without_map(tmp_path: Path) -> None:
    (tmp_path / "maps").mkdir()
    loc = tmp_path / "recorded_trackfiles" / "LOC_A"
    loc.mkdir(parents=True)
    _write(loc, [_row(1, 1)])
    with pytest.raises(DataError, match=r"LOC_A\.osm: map missing for recordings of LOC_A"):
        find_recordings(tmp_path)


def test_empty_data_root(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"recorded_trackfiles: no recordings"):
        find_recordings(tmp_path)
