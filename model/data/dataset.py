"""In-memory dataset over the scene cache: `Scene` by index, and shuffled `SceneBatch` iteration."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from model.data.cache import ensure_map, ensure_recording
from model.data.lanes import LaneSet
from model.data.scene import Scene, SceneBatch, collate

_AGENT_KEYS = ("track_ids", "hist_xy", "hist_mask", "pose", "size", "fut_xy", "fut_mask", "fut_psi", "scored")


class SceneDataset:
    """Scenes of a list of recordings, loaded from the cache into memory.

    Args:
        cache_dir: the cache written by `srefiner data preprocess`.
        recordings: recording names, e.g. "DR_USA_Roundabout_FT/vehicle_tracks_000".
        data_root: if given, missing or stale cache files are (re)built from it, else they raise DataError.
    """

    def __init__(self, cache_dir: Path, recordings: Sequence[str], data_root: Path | None = None) -> None:
        self.recordings = list(recordings)
        self._maps: dict[str, LaneSet] = {}
        self._recs = []
        for r in self.recordings:
            loc = r.split("/")[0]
            if loc not in self._maps:
                self._maps[loc] = ensure_map(data_root, cache_dir, loc)
            self._recs.append(ensure_recording(data_root, cache_dir, r))
        counts = [len(a["window"]) for a in self._recs]
        self._rec_of = np.repeat(np.arange(len(counts)), counts)
        self._local = np.concatenate([np.arange(c) for c in counts]) if counts else np.zeros(0, np.int64)

    def __len__(self) -> int:
        return int(self._rec_of.shape[0])

    def scene_id(self, index: int) -> tuple[str, int]:
        """(recording, window index in that recording) of scene `index`."""
        rec = self._recs[self._rec_of[index]]
        return self.recordings[self._rec_of[index]], int(rec["window"][self._local[index]])

    def __getitem__(self, index: int) -> Scene:
        if not -len(self) <= index < len(self):
            raise IndexError(index)
        index = index % len(self)
        recording = self.recordings[self._rec_of[index]]
        a, j = self._recs[self._rec_of[index]], int(self._local[index])
        lanes = self._maps[recording.split("/")[0]]
        ag = slice(int(a["agent_offsets"][j]), int(a["agent_offsets"][j + 1]))
        idx = a["lane_idx"][int(a["lane_offsets"][j]) : int(a["lane_offsets"][j + 1])]
        origin = a["origin"][j]
        return Scene(
            recording=recording,
            window=int(a["window"][j]),
            origin=origin,
            **{k: a[k][ag] for k in _AGENT_KEYS},
            lanes=(lanes.points[idx] - origin).astype(np.float32),
            lane_attr=lanes.attr[idx],
        )

    def num_scored(self) -> np.ndarray:
        """(len,) scored agents per scene."""
        return self._per_scene(lambda a: np.add.reduceat(a["scored"].astype(np.int64), a["agent_offsets"][:-1]))

    def num_agents(self) -> np.ndarray:
        """(len,) context agents per scene."""
        return self._per_scene(lambda a: np.diff(a["agent_offsets"]))

    def num_lanes(self) -> np.ndarray:
        """(len,) lanes per scene."""
        return self._per_scene(lambda a: np.diff(a["lane_offsets"]))

    def _per_scene(self, fn) -> np.ndarray:  # noqa: ANN001
        parts = [np.asarray(fn(a), dtype=np.int64) for a in self._recs if len(a["window"])]
        return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def iter_batches(
    dataset: SceneDataset, batch_size: int, shuffle: bool = False, seed: int = 0, drop_last: bool = False
) -> Iterator[SceneBatch]:
    """Yield `SceneBatch`es of `batch_size` scenes (a seeded permutation when `shuffle`)."""
    order = np.random.default_rng(seed).permutation(len(dataset)) if shuffle else np.arange(len(dataset))
    stop = len(order) - (len(order) % batch_size if drop_last else 0)
    for i in range(0, stop, batch_size):
        yield collate([dataset[int(k)] for k in order[i : i + batch_size]])
