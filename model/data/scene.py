"""The scene structure shared by every reader, the cache, both networks and the service.

A `Scene` is unpadded numpy (one scene); `collate` pads a list of scenes into one dense `SceneBatch`
with boolean masks. All coordinates are in the scene frame: map x/y minus `origin` (metres), no rotation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

import numpy as np


@dataclass
class Scene:
    """One window of one recording.

    Shapes: A context agents (state at the present step), H observed steps (last = present),
    T future steps, L lanes, P points per lane, C lane attributes.

    Attributes:
        recording: recording identifier, e.g. "DR_USA_Roundabout_FT/vehicle_tracks_000".
        window: index of the window in its recording.
        origin: (2,) float64, map-frame position of the scene-frame origin.
        track_ids: (A,) int64.
        hist_xy: (A, H, 2) float32, observed positions, zero where `hist_mask` is False.
        hist_mask: (A, H) bool; `hist_mask[:, -1]` is all True.
        pose: (A, 3) float32, present x, y, heading (rad).
        size: (A, 2) float32, length and width (m).
        fut_xy: (A, T, 2) float32, ground-truth future, zero where `fut_mask` is False.
        fut_mask: (A, T) bool.
        fut_psi: (A, T) float32, ground-truth heading (rad).
        scored: (A,) bool, agents with a state at every step of the window.
        lanes: (L, P, 2) float32, centerline pieces.
        lane_attr: (L, C) float32, see `model.io_spec.LANE_ATTRS`.
    """

    recording: str
    window: int
    origin: np.ndarray
    track_ids: np.ndarray
    hist_xy: np.ndarray
    hist_mask: np.ndarray
    pose: np.ndarray
    size: np.ndarray
    fut_xy: np.ndarray
    fut_mask: np.ndarray
    fut_psi: np.ndarray
    scored: np.ndarray
    lanes: np.ndarray
    lane_attr: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(self.track_ids.shape[0])

    @property
    def num_lanes(self) -> int:
        return int(self.lanes.shape[0])


@dataclass
class SceneBatch:
    """Dense padded batch of B scenes (numpy). Padding is zero and masked False.

    Attributes:
        hist_xy (B, A, H, 2), hist_mask (B, A, H), pose (B, A, 3), size (B, A, 2), agent_mask (B, A),
        fut_xy (B, A, T, 2), fut_mask (B, A, T), fut_psi (B, A, T), scored (B, A),
        lanes (B, L, P, 2), lane_attr (B, L, C), lane_mask (B, L), origin (B, 2) float64.
    """

    hist_xy: np.ndarray
    hist_mask: np.ndarray
    pose: np.ndarray
    size: np.ndarray
    agent_mask: np.ndarray
    fut_xy: np.ndarray
    fut_mask: np.ndarray
    fut_psi: np.ndarray
    scored: np.ndarray
    lanes: np.ndarray
    lane_attr: np.ndarray
    lane_mask: np.ndarray
    origin: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


_AGENT_FIELDS = ("hist_xy", "hist_mask", "pose", "size", "fut_xy", "fut_mask", "fut_psi", "scored")
_LANE_FIELDS = ("lanes", "lane_attr")


def pad_stack(arrays: Sequence[np.ndarray], length: int) -> np.ndarray:
    """Stack arrays that differ only in their first axis, zero-padding that axis to `length`."""
    first = arrays[0]
    out = np.zeros((len(arrays), length, *first.shape[1:]), dtype=first.dtype)
    for b, a in enumerate(arrays):
        out[b, : a.shape[0]] = a
    return out


def valid_mask(counts: Sequence[int], length: int) -> np.ndarray:
    """(B, length) bool, True for the first counts[b] entries of row b."""
    return np.arange(length)[None, :] < np.asarray(counts)[:, None]


def collate(scenes: Sequence[Scene], min_agents: int = 1, min_lanes: int = 1) -> SceneBatch:
    """Pad scenes to the largest agent and lane counts in the list (at least `min_agents`/`min_lanes`)."""
    a_max = max(min_agents, *(s.num_agents for s in scenes))
    l_max = max(min_lanes, *(s.num_lanes for s in scenes))
    agent = {k: pad_stack([getattr(s, k) for s in scenes], a_max) for k in _AGENT_FIELDS}
    lane = {k: pad_stack([getattr(s, k) for s in scenes], l_max) for k in _LANE_FIELDS}
    return SceneBatch(
        **agent,
        **lane,
        agent_mask=valid_mask([s.num_agents for s in scenes], a_max),
        lane_mask=valid_mask([s.num_lanes for s in scenes], l_max),
        origin=np.stack([s.origin for s in scenes]).astype(np.float64),
    )


def hide_history(batch: SceneBatch, hide: np.ndarray) -> SceneBatch:
    """A copy of `batch` where the agents marked in `hide` (B, A) bool keep only their present step as history:
    what a Refine request without `history_xy` looks like to the network."""
    mask = batch.hist_mask.copy()
    mask[hide, :-1] = False
    xy = np.where(mask[..., None], batch.hist_xy, 0.0).astype(np.float32)
    return replace(batch, hist_xy=xy, hist_mask=mask)


def hide_lanes(batch: SceneBatch) -> SceneBatch:
    """A copy of `batch` with every lane masked (the arrays kept): a scene whose map is unknown."""
    return replace(batch, lane_mask=np.zeros_like(batch.lane_mask))


# What a degraded forecaster reads of a scene: everything, only each agent's present pose, or no lanes.
VIEWS = ("full", "no-history", "no-map")


def scene_view(view: str, batch: SceneBatch) -> SceneBatch:
    """`batch` as a forecaster with `view` (one of VIEWS) sees it; "full" returns `batch` itself."""
    if view == "no-history":
        return hide_history(batch, batch.agent_mask)
    if view == "no-map":
        return hide_lanes(batch)
    if view != "full":
        raise ValueError(f"view must be one of {VIEWS}, got {view!r}")
    return batch
