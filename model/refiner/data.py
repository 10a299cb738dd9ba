"""Cached baseline predictions that the refiner trains on: one `.npz` per recording.

Format (`<pred_dir>/<LOCATION>/<vehicle_tracks_NNN>.npz`, i.e. the recording name + ".npz"):
    modes:   (N, K, T, 2) float32, scene frame of each scene (the same frame as `Scene.fut_xy`), where N is
             the total number of agents over the recording's scenes, concatenated in the scene cache's order
             (scene by scene, agents in `Scene.track_ids` order).
    offsets: (S + 1,) int64, agents of scene s are modes[offsets[s]:offsets[s + 1]]; S = scenes (windows).
    windows: (S,) int64, the `Scene.window` index of each scene (checked on load).
    embeds:  optional (N, K, E) float16, the forecaster's per-(agent, mode) embedding (only our own baseline's,
             `predict-cache --embeddings`; read by the embedding-aware `Predict` refiner).
Any forecaster can feed the refiner by writing these files with `save_predictions`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from model.data.scene import SceneBatch, pad_stack


def prediction_file(pred_dir: str | Path, recording: str) -> Path:
    """Path of the prediction file of a recording, e.g. ".../DR_USA_Roundabout_FT/vehicle_tracks_000.npz"."""
    return Path(pred_dir) / f"{recording}.npz"


def save_predictions(
    pred_dir: str | Path,
    recording: str,
    modes: Sequence[np.ndarray],
    windows: Sequence[int],
    embeds: Sequence[np.ndarray] | None = None,
) -> Path:
    """Write one recording's predictions.

    Args:
        modes: per scene s, (A_s, K, T, 2) float32 scene frame, in the scene cache's agent order.
        windows: per scene, its `Scene.window` index.
        embeds: optional, per scene s, (A_s, K, E) per-mode embeddings (stored as float16).
    """
    if len(modes) != len(windows):
        raise ValueError(f"{len(modes)} scenes of modes but {len(windows)} windows")
    counts = [int(m.shape[0]) for m in modes]
    path = prediction_file(pred_dir, recording)
    path.parent.mkdir(parents=True, exist_ok=True)
    stacked = np.concatenate(modes).astype(np.float32) if modes else np.zeros((0, 0, 0, 2), np.float32)
    tmp = path.with_suffix(".tmp.npz")
    extra = {}
    if embeds is not None:
        if [int(e.shape[0]) for e in embeds] != counts:
            raise ValueError("embeds must have one row per agent of each scene, like modes")
        extra["embeds"] = np.concatenate(embeds).astype(np.float16)
    np.savez(
        tmp,
        modes=stacked,
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        windows=np.asarray(windows, dtype=np.int64),
        **extra,
    )
    tmp.replace(path)
    return path


class Predictions:
    """All prediction files of a list of recordings, looked up by (recording, window)."""

    def __init__(self, pred_dir: str | Path, recordings: Sequence[str], missing_ok: bool = False) -> None:
        self._recs: dict[str, dict[str, np.ndarray]] = {}
        self._row: dict[tuple[str, int], int] = {}
        for r in recordings:
            path = prediction_file(pred_dir, r)
            if not path.exists():
                if missing_ok:
                    continue
                raise FileNotFoundError(f"no baseline predictions for {r}: {path}")
            with np.load(path) as z:
                self._recs[r] = {k: z[k] for k in ("modes", "offsets", "windows", "embeds") if k in z.files}
            for s, w in enumerate(self._recs[r]["windows"]):
                self._row[(r, int(w))] = s

    def __contains__(self, key: tuple[str, int]) -> bool:
        return key in self._row

    def scene(self, recording: str, window: int, key: str = "modes") -> np.ndarray:
        """(A, K, T, 2) float32 modes of one scene (or its (A, K, E) float16 `embeds`)."""
        a = self._recs[recording]
        if key not in a:  # only `embeds` is optional
            raise ValueError(f"predictions of {recording} have no embeddings (run predict-cache --embeddings)")
        s = self._row[(recording, window)]
        return a[key][int(a["offsets"][s]) : int(a["offsets"][s + 1])]

    def batch(self, scene_ids: Sequence[tuple[str, int]], num_agents: int) -> np.ndarray:
        """(B, num_agents, K, T, 2) zero-padded modes of the scenes of one collated batch."""
        return pad_stack([self.scene(r, w) for r, w in scene_ids], num_agents)

    def embeds(self, scene_ids: Sequence[tuple[str, int]], num_agents: int) -> np.ndarray:
        """(B, num_agents, K, E) float32 zero-padded per-mode embeddings (files written with `embeds`)."""
        return pad_stack([self.scene(r, w, "embeds").astype(np.float32) for r, w in scene_ids], num_agents)


def load_predictions(pred_dir: str | Path, recording: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(modes (N, K, T, 2), offsets (S + 1,), windows (S,)) of one recording."""
    with np.load(prediction_file(pred_dir, recording)) as z:
        return z["modes"], z["offsets"], z["windows"]


def gt_noise_modes(batch: SceneBatch, k: int, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Development stand-in for a forecaster: GT future + a random offset growing in time, (B, A, K, T, 2).

    Steps without GT hold the last valid GT position (or the present one), so it is defined everywhere.
    """
    b, a, steps = batch.fut_mask.shape
    last = np.where(batch.fut_mask, np.arange(steps), -1)
    last = np.maximum.accumulate(last, axis=-1)  # (B, A, T) index of the last valid step, -1 if none yet
    held = np.take_along_axis(batch.fut_xy, np.maximum(last, 0)[..., None], axis=2)
    base = np.where(last[..., None] >= 0, held, batch.pose[:, :, None, :2])
    drift = rng.normal(0.0, sigma, size=(b, a, k, 1, 2)) * np.linspace(0.1, 1.0, steps)[:, None]
    return (base[:, :, None] + drift).astype(np.float32)


def mirror_scenes(
    batch: SceneBatch, modes: np.ndarray, prob: float, rng: np.random.Generator
) -> tuple[SceneBatch, np.ndarray]:
    """Mirror-image copies of whole scenes about the scene frame's y axis (training augmentation): with probability
    `prob` per scene, x -> -x of every position (history, present pose, future, lanes, modes) and heading
    psi -> pi - psi, so the scene stays physically consistent (lane attributes carry no handedness; lane point order,
    i.e. the direction of travel, is kept). Distances, hence every metric, are unchanged.

    Args:
        batch: padded scenes (scene frame); modes: (B, A, K, T, 2) their initial modes, same frame.
    Returns:
        (batch, modes) with the chosen scenes mirrored (copies; the rest unchanged).
    """
    on = rng.random(len(batch.pose)) < prob
    if not on.any():
        return batch, modes
    sign = np.where(on, -1.0, 1.0).astype(np.float32)

    def flip_x(x: np.ndarray) -> np.ndarray:
        shape = (-1,) + (1,) * (x.ndim - 1)
        return np.concatenate([x[..., :1] * sign.reshape(shape), x[..., 1:]], -1).astype(x.dtype)

    def flip_psi(psi: np.ndarray) -> np.ndarray:
        shape = (-1,) + (1,) * (psi.ndim - 1)
        flipped = np.arctan2(np.sin(psi), -np.cos(psi))  # pi - psi, wrapped to (-pi, pi]
        return np.where(on.reshape(shape), flipped, psi).astype(psi.dtype)

    pose = np.concatenate([flip_x(batch.pose[..., :2]), flip_psi(batch.pose[..., 2:])], -1)
    out = replace(
        batch,
        hist_xy=flip_x(batch.hist_xy),
        pose=pose,
        fut_xy=flip_x(batch.fut_xy),
        fut_psi=flip_psi(batch.fut_psi),
        lanes=flip_x(batch.lanes),
    )
    return out, flip_x(modes)


def perturb_modes(
    modes: np.ndarray, pose: np.ndarray, prob: float, speed_std: float, heading_std: float, rng: np.random.Generator
) -> np.ndarray:
    """Randomly stretched and rotated copies of the modes (training-input augmentation).

    Args:
        modes: (B, A, K, T, 2) scene frame; pose: (B, A, 3) present x, y, heading.
        prob: per-scene probability of perturbing; speed_std / heading_std: std of the speed factor around 1 and
            of the rotation (rad) about the agent's present position, drawn per (agent, mode).
    Returns:
        (B, A, K, T, 2) float32, the same frame.
    """
    b, a, k = modes.shape[:3]
    on = rng.random(b) < prob
    scale = 1.0 + speed_std * rng.standard_normal((b, a, k)) * on[:, None, None]
    theta = heading_std * rng.standard_normal((b, a, k)) * on[:, None, None]
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    rel = modes - pose[:, :, None, None, :2]
    x, y = rel[..., 0], rel[..., 1]
    out = np.stack([c * x - s * y, s * x + c * y], axis=-1) * scale[..., None, None]
    return (out + pose[:, :, None, None, :2]).astype(np.float32)
