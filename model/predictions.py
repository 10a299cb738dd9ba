"""Cached forecaster predictions, one `.npz` per recording, aligned with the scene cache.

Layout of `<pred_dir>/<LOCATION>/vehicle_tracks_NNN.npz`:
    modes: float32 (N, K, T, 2), scene frame, metres; N = all context agents of all scenes of the recording,
        in the scene cache's agent order.
    agent_offsets: int64 (S + 1,); scene s owns rows agent_offsets[s]:agent_offsets[s + 1].
    source: str, which forecaster produced them (e.g. the checkpoint's sha256).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def prediction_file(pred_dir: Path, recording: str) -> Path:
    return Path(pred_dir) / f"{recording}.npz"


def save_predictions(pred_dir: Path, recording: str, modes: list[np.ndarray], source: str) -> Path:
    """Write one recording's predictions; `modes[s]` is scene s's (A_s, K, T, 2) array."""
    path = prediction_file(pred_dir, recording)
    path.parent.mkdir(parents=True, exist_ok=True)
    counts = [m.shape[0] for m in modes]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    np.savez(tmp, modes=np.concatenate(modes).astype(np.float32), agent_offsets=offsets, source=np.array(source))
    tmp.replace(path)
    return path


class PredictionStore:
    """Per-scene lookup of cached predictions for a list of recordings (loaded into memory)."""

    def __init__(self, pred_dir: Path, recordings: list[str]) -> None:
        self._modes, self._offsets = [], []
        for r in recordings:
            path = prediction_file(pred_dir, r)
            if not path.is_file():
                raise FileNotFoundError(f"{path}: no cached predictions; run `srefiner predict-cache`")
            with np.load(path) as z:
                self._modes.append(z["modes"])
                self._offsets.append(z["agent_offsets"])
        counts = [len(o) - 1 for o in self._offsets]
        self._rec_of = np.repeat(np.arange(len(counts)), counts)
        self._local = np.concatenate([np.arange(c) for c in counts]) if counts else np.zeros(0, np.int64)

    def __len__(self) -> int:
        return int(self._rec_of.shape[0])

    def __getitem__(self, index: int) -> np.ndarray:
        """(A, K, T, 2) modes of scene `index` (same indexing as SceneDataset over the same recordings)."""
        r, j = self._rec_of[index], self._local[index]
        o = self._offsets[r]
        return self._modes[r][o[j] : o[j + 1]]
