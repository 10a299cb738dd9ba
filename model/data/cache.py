"""On-disk scene cache: one .npz per recording (ragged arrays + offsets) and one per map (lane pieces).

Layout: CACHE/maps/<LOCATION>.npz, CACHE/recordings/<LOCATION>/vehicle_tracks_NNN.npz. Each file stores
`spec` (cache version + every constant that shapes its content) and `key` (spec + source file stats);
a file whose key does not match is stale and rebuilt by `ensure_*` / `preprocess`.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np

from model import io_spec
from model.data import interaction as ia
from model.data.errors import DataError
from model.data.lanes import LaneSet

CACHE_VERSION = 3
SPEC = hashlib.sha1(
    repr(
        (CACHE_VERSION, asdict(ia.WindowConfig()), io_spec.LANE_MAX_LENGTH, io_spec.LANE_POINTS, io_spec.LANE_ATTRS)
    ).encode()
).hexdigest()[:16]


def map_file(cache_dir: Path, location: str) -> Path:
    return Path(cache_dir) / "maps" / f"{location}.npz"


def recording_file(cache_dir: Path, recording: str) -> Path:
    return Path(cache_dir) / "recordings" / f"{recording}.npz"


def _stat_key(*paths: Path) -> str:
    stats = [(p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in paths]
    return hashlib.sha1(repr((SPEC, stats)).encode()).hexdigest()[:16]


def _save(path: Path, key: str, arrays: dict[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez(tmp, key=np.array(key), spec=np.array(SPEC), **arrays)
    os.replace(tmp, path)


def _load(path: Path, key: str | None) -> dict[str, np.ndarray] | None:
    """Arrays of a cache file, or None when it is missing or stale (`key` None: check only the spec)."""
    if not path.is_file():
        return None
    with np.load(path) as z:
        if str(z["spec"]) != SPEC or (key is not None and str(z["key"]) != key):
            return None
        return {k: z[k] for k in z.files if k not in ("key", "spec")}


def _existing_map(data_root: Path, location: str) -> Path:
    path = ia.map_path(data_root, location)
    if not path.is_file():
        raise DataError(f"{path}: map not found (expected DATA_ROOT/maps/<LOCATION>.osm)")
    return path


def _map_key(data_root: Path, location: str) -> str:
    return _stat_key(_existing_map(data_root, location))


def _recording_key(data_root: Path, recording: str) -> str:
    location = recording.split("/")[0]
    return _stat_key(ia.track_path(data_root, recording), _existing_map(data_root, location))


def ensure_map(data_root: Path | None, cache_dir: Path, location: str) -> LaneSet:
    """The location's LaneSet from the cache, (re)built from `data_root` when missing or stale."""
    path = map_file(cache_dir, location)
    key = _map_key(data_root, location) if data_root is not None else None
    arrays = _load(path, key)
    if arrays is None:
        if data_root is None:
            raise DataError(f"{path}: map cache missing or stale; run `srefiner data preprocess`")
        lanes = ia.load_lane_set(ia.map_path(data_root, location))
        _save(path, key, {"points": lanes.points, "attr": lanes.attr, "source_id": lanes.source_id})
        return lanes
    return LaneSet(arrays["points"], arrays["attr"], arrays["source_id"])


def ensure_recording(data_root: Path | None, cache_dir: Path, recording: str) -> dict[str, np.ndarray]:
    """A recording's window arrays (see `interaction.build_windows`), (re)built when missing or stale."""
    path = recording_file(cache_dir, recording)
    key = _recording_key(data_root, recording) if data_root is not None else None
    arrays = _load(path, key)
    if arrays is None:
        if data_root is None:
            raise DataError(f"{path}: recording cache missing or stale; run `srefiner data preprocess`")
        lanes = ensure_map(data_root, cache_dir, recording.split("/")[0])
        arrays = ia.build_windows(ia.read_tracks(ia.track_path(data_root, recording)), lanes)
        _save(path, key, arrays)
    return arrays


def _build_one(args: tuple[Path, Path, str]) -> int:
    data_root, cache_dir, recording = args
    return len(ensure_recording(data_root, cache_dir, recording)["window"])


def preprocess(data_root: Path, cache_dir: Path, recordings: Sequence[str], workers: int = 1) -> int:
    """Build (or check) the cache for `recordings` and their maps; returns the number of scenes."""
    from tqdm import tqdm

    for location in sorted({r.split("/")[0] for r in recordings}):
        ensure_map(data_root, cache_dir, location)
    jobs = [(Path(data_root), Path(cache_dir), r) for r in recordings]
    bar = tqdm(total=len(jobs), desc="recordings", unit="rec")
    total = 0
    if workers <= 1:
        for job in jobs:
            total += _build_one(job)
            bar.update()
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for n in pool.map(_build_one, jobs):
                total += n
                bar.update()
    bar.close()
    return total
