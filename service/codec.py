"""Proto <-> numpy: per-scene validation and decoding, padded batches, response encoding.

Per-agent fields are read as columns and results written from arrays (`service.wire`: packed payloads as
bytes, no per-float Python work); lanes of any length are cut and resampled for all lanes of a scene
at once.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from model import io_spec
from service import wire
from service._proto import refiner_pb2 as pb
from service.lane_cache import LaneCache, lanes_key

K, T, H = io_spec.NUM_MODES, io_spec.FUT_STEPS, io_spec.HIST_STEPS
P, C = io_spec.LANE_POINTS, io_spec.LANE_ATTR_DIM
MODE_FLOATS = K * T * 2
MAX_ABS_COORD, MAX_SIZE_M = io_spec.MAX_ABS_COORD, io_spec.MAX_SIZE_M
MAX_VIOLATIONS = 8  # per scene
POSE_FIELDS = ("x", "y", "heading")


@dataclass
class SceneArrays:
    """One decoded, valid scene (scene frame, metres). A agents, L lane pieces.

    ids (A,) int64; pose (A, 3); modes (A, K, T, 2) or None (Predict); hist_xy (A, H, 2);
    hist_mask (A, H) bool; lanes (L, P, 2); lane_attr (L, C).
    """

    ids: np.ndarray
    pose: np.ndarray
    modes: np.ndarray | None
    hist_xy: np.ndarray
    hist_mask: np.ndarray
    lanes: np.ndarray
    lane_attr: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(self.ids.shape[0])

    @property
    def num_lanes(self) -> int:
        return int(self.lanes.shape[0])


class Invalid(Exception):
    """A scene failed validation; `violations` are (field path, description)."""

    def __init__(self, violations: list[tuple[str, str]]) -> None:
        super().__init__(violations[0][0] + ": " + violations[0][1])
        self.violations = violations


def _first_bad(bad_rows: np.ndarray) -> int:
    return int(np.flatnonzero(bad_rows)[0])


def _packed(col: wire.Repeated, field: str, width: int, path: str, what: str, rows: np.ndarray) -> np.ndarray:
    """(len(rows), width) float32 of one repeated field of the agents `rows` (their values are all of `col`'s:
    every other agent has none); raises Invalid on length."""
    lengths = col.counts[rows]
    if (lengths != width).any():
        i = int(rows[_first_bad(lengths != width)])
        raise Invalid([(f"{path}.agents[{i}].{field}", _length_message(field, int(col.counts[i]), width, what))])
    return col.values.reshape(len(rows), width)


def _length_message(field: str, got: int, want: int, what: str) -> str:
    if field == "modes_xy" and got and got % (2 * T) == 0:
        return f"K mismatch: {got // (2 * T)} modes of T={T} steps, expected K={K} ({what})"
    if field == "modes_xy" and got and got % (2 * K) == 0:
        return f"wrong horizon: {got // (2 * K)} steps per mode, expected T={T} ({what})"
    if field == "history_xy" and got and got % 2 == 0:
        return f"wrong history length: {got // 2} steps, expected H={H} ({what})"
    return f"expected {want} floats ({what}), got {got}"


def _bad_coord(v: float) -> str:
    return "non-finite value" if not np.isfinite(v) else f"|value| > {MAX_ABS_COORD:g} m (metres expected)"


def _check_values(arr: np.ndarray, path: str, name: Callable[[int], str]) -> None:
    """(A, N) per-agent values: raise Invalid at each non-finite or huge one (a few), naming the field
    `agents[row].<name(col)>`."""
    bad = ~np.isfinite(arr) | (np.abs(arr) > MAX_ABS_COORD)
    if not bad.any():
        return
    raise Invalid(
        [
            (f"{path}.agents[{row}].{name(col)}", _bad_coord(arr[row, col]))
            for row, col in np.argwhere(bad)[:MAX_VIOLATIONS]
        ]
    )


def _packed_name(field: str, index_div: int) -> Callable[[int], str]:
    """Field name of flat index `col` of a packed array: `field[col // index_div]`."""
    return lambda col: f"{field}[{col // index_div}]"


def _check_sizes(cols: wire.SceneColumns, path: str) -> None:
    """Optional length / width: finite, > 0 and <= MAX_SIZE_M where set."""
    if not (cols.has_length.any() or cols.has_width.any()):
        return
    size = np.stack([cols.length, cols.width], 1)
    bad = np.stack([cols.has_length, cols.has_width], 1) & ~((size > 0.0) & (size <= MAX_SIZE_M))  # NaN fails
    if bad.any():
        raise Invalid(
            [
                (f"{path}.agents[{i}].{('length', 'width')[j]}", f"must be in (0, {MAX_SIZE_M:g}] m")
                for i, j in np.argwhere(bad)[:MAX_VIOLATIONS]
            ]
        )


def check_probs(values: Sequence[float] | np.ndarray, field: str) -> None:
    """Optional mode probabilities: none, or K finite values in [0, 1]."""
    if not len(values):
        return
    if len(values) != K:
        raise Invalid([(field, f"expected {K} mode probabilities or none, got {len(values)}")])
    arr = np.array(values, np.float64)
    ok = (arr >= 0.0) & (arr <= 1.0)  # NaN fails both
    if not ok.all():
        raise Invalid([(f"{field}[{_first_bad(~ok)}]", "must be a finite probability in [0, 1]")])


def _check_agent_probs(col: wire.Repeated, path: str) -> None:
    """Every agent's optional mode probabilities (`check_probs`), the first bad agent named."""
    if not col.counts.any():
        return
    agent_of = np.repeat(np.arange(len(col.counts)), col.counts)
    bad_value = ~((col.values >= 0.0) & (col.values <= 1.0))  # NaN fails both
    bad = (col.counts != 0) & (col.counts != K)
    bad[agent_of[bad_value]] = True
    if bad.any():
        i = _first_bad(bad)
        start = int(col.counts[:i].sum())
        check_probs(col.values[start : start + col.counts[i]], f"{path}.agents[{i}].mode_probs")


def _agents(
    cols: wire.SceneColumns, path: str, need_modes: bool, need_history: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    n = cols.count
    if n == 0:
        raise Invalid([(f"{path}.agents", "empty scene: at least one agent is required")])
    if n > io_spec.MAX_AGENTS:
        raise Invalid([(f"{path}.agents", f"{n} agents > limit {io_spec.MAX_AGENTS}")])
    ids = cols.ids
    if len(set(ids.tolist())) < n:
        uniq, counts = np.unique(ids, return_counts=True)
        dup = uniq[counts > 1][0]
        i = int(np.flatnonzero(ids == dup)[1])
        raise Invalid([(f"{path}.agents[{i}].id", f"duplicate agent id {dup}")])
    pose = cols.pose
    _check_values(pose, path, POSE_FIELDS.__getitem__)  # x, y, heading: the proto field names
    _check_sizes(cols, path)
    _check_agent_probs(cols.lists["mode_probs"], path)
    modes = None
    if need_modes:
        what = f"K*T*2 = {K}*{T}*2 for Refine"
        flat = _packed(cols.lists["modes_xy"], "modes_xy", MODE_FLOATS, path, what, np.arange(n))
        _check_values(flat, path, _packed_name("modes_xy", T * 2))
        modes = flat.reshape(n, K, T, 2)
    # Predict needs every agent's history; Refine reads it where sent (an agent without it gets only its present
    # pose as history, which the refiner was trained to handle).
    hist_xy, hist_mask = _history(cols, path, pose, required=need_history)
    return ids, pose, modes, hist_xy, hist_mask


def _history(cols: wire.SceneColumns, path: str, pose: np.ndarray, required: bool) -> tuple[np.ndarray, ...]:
    n = cols.count
    xy, flags = cols.lists["history_xy"], cols.lists["history_valid"]
    has = xy.counts > 0
    everyone = bool(has.all())
    if required and not everyone:
        i = _first_bad(~has)
        raise Invalid([(f"{path}.agents[{i}].history_xy", f"required by Predict: H*2 = {H * 2} floats")])
    if not has.any():
        return _present_only(pose)
    rows = np.arange(n) if everyone else np.flatnonzero(has)
    flat = _packed(xy, "history_xy", H * 2, path, f"H*2 = {H}*2", rows).reshape(-1, H, 2)
    vlen = flags.counts[rows]  # the flags of agents without history are not read
    if ((vlen != 0) & (vlen != H)).any():
        i = int(rows[_first_bad((vlen != 0) & (vlen != H))])
        raise Invalid([(f"{path}.agents[{i}].history_valid", f"expected {H} booleans or none")])
    if everyone and (vlen == H).all():
        valid = flags.values.reshape(n, H)
    else:
        valid = np.ones((len(rows), H), bool)
        starts = (np.cumsum(flags.counts) - flags.counts)[rows[vlen == H]]
        valid[vlen == H] = flags.values[starts[:, None] + np.arange(H)]
    if not valid[:, -1].all():
        i = int(rows[_first_bad(~valid[:, -1])])
        raise Invalid([(f"{path}.agents[{i}].history_valid[{H - 1}]", "the present step must be valid")])
    flat = np.where(valid[..., None], flat, np.float32(0.0))  # invalid steps are not read, whatever they hold
    try:
        _check_values(flat.reshape(-1, H * 2), path, _packed_name("history_xy", 2))
    except Invalid as e:  # re-index the rows of `flat` (agents with history) to agent indices
        raise Invalid([(_reindex(f, rows), d) for f, d in e.violations]) from None
    if everyone:
        return flat, valid
    hist_xy, hist_mask = _present_only(pose)
    hist_xy[rows], hist_mask[rows] = flat, valid
    return hist_xy, hist_mask


def _present_only(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, H, 2) history and (A, H) mask holding only each agent's present position."""
    hist_xy, hist_mask = np.zeros((len(pose), H, 2), np.float32), np.zeros((len(pose), H), bool)
    hist_xy[:, -1], hist_mask[:, -1] = pose[:, :2], True
    return hist_xy, hist_mask


def _reindex(field: str, rows: np.ndarray) -> str:
    head, rest = field.split(".agents[", 1)
    i, tail = rest.split("]", 1)
    return f"{head}.agents[{rows[int(i)]}]{tail}"


def _lanes(scene: pb.Scene, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate, cut and resample the lanes; the piece count is checked before any resampling."""
    lanes = scene.lanes
    if len(lanes) > io_spec.MAX_LANES:
        raise Invalid([(f"{path}.lanes", f"{len(lanes)} lanes > limit {io_spec.MAX_LANES}")])
    if not lanes:
        return np.zeros((0, P, 2), np.float32), np.zeros((0, C), np.float32)
    counts = np.fromiter((len(ln.points_xy) for ln in lanes), dtype=np.int64, count=len(lanes))
    bad = (counts < 4) | (counts % 2 == 1)
    if bad.any():
        raise Invalid([(f"{path}.lanes[{_first_bad(bad)}].points_xy", "need [N][2] floats with N >= 2")])
    if counts.sum() // 2 > io_spec.MAX_LANE_POINTS_PER_SCENE:
        limit = io_spec.MAX_LANE_POINTS_PER_SCENE
        raise Invalid([(f"{path}.lanes", f"{counts.sum() // 2} lane points > limit {limit} per scene")])
    attr = lane_attributes(lanes)
    width = attr[:, io_spec.LANE_WIDTH]
    bad_width = ~((width > 0) & (width <= MAX_SIZE_M))  # NaN and +-Inf fail
    if bad_width.any():
        raise Invalid([(f"{path}.lanes[{_first_bad(bad_width)}].width", f"must be in (0, {MAX_SIZE_M:g}] m")])
    pts = np.fromiter(
        itertools.chain.from_iterable(ln.points_xy for ln in lanes), np.float32, count=int(counts.sum())
    ).reshape(-1, 2)
    fin = np.asarray(np.isfinite(pts).all(1) & (np.abs(pts) <= MAX_ABS_COORD).all(1))
    if not fin.all():
        lane_of = np.repeat(np.arange(len(lanes)), counts // 2)
        raise Invalid([(f"{path}.lanes[{lane_of[_first_bad(~fin)]}].points_xy", "non-finite or huge value")])
    pts64 = pts.astype(np.float64)
    arc = arc_lengths(pts64, counts // 2)
    n_pieces = int(arc.pieces.sum())
    if n_pieces > io_spec.MAX_LANES:
        raise Invalid(
            [
                (
                    f"{path}.lanes",
                    f"{n_pieces} lane pieces of <= {io_spec.LANE_MAX_LENGTH:g} m > limit {io_spec.MAX_LANES}",
                )
            ]
        )
    pieces, lane_of_piece = cut_and_resample(pts64, counts // 2, arc)
    return pieces.astype(np.float32), attr[lane_of_piece]


def _cached_lanes(
    scene: pb.Scene, serialized: list[bytes], path: str, cache: LaneCache | None
) -> tuple[np.ndarray, np.ndarray]:
    if cache is None or not scene.lanes:
        return _lanes(scene, path)
    key = lanes_key(serialized)
    hit = cache.get(key)
    return hit if hit is not None else cache.put(key, _lanes(scene, path))  # Invalid lanes are never stored


def lane_attributes(lanes: Sequence[pb.Lane]) -> np.ndarray:
    """(N, C) float32 in io_spec.LANE_ATTRS order; missing width = 3.5 m; UNSPECIFIED subtype = road."""
    raw = np.array(
        [
            (
                ln.width if ln.HasField("width") else io_spec.DEFAULT_LANE_WIDTH,
                ln.one_way,
                ln.intersection,
                ln.subtype,
            )
            for ln in lanes
        ],
        np.float64,
    ).reshape(len(lanes), 4)
    sub = raw[:, 3].astype(np.int64)
    sub = np.where((sub < pb.LANE_SUBTYPE_ROAD) | (sub > pb.LANE_SUBTYPE_OTHER), pb.LANE_SUBTYPE_ROAD, sub)
    attr = np.zeros((len(lanes), C), np.float32)
    attr[:, [io_spec.LANE_WIDTH, io_spec.LANE_ONE_WAY, io_spec.LANE_INTERSECTION]] = raw[:, :3]
    attr[np.arange(len(lanes)), io_spec.LANE_SUBTYPES.start + sub - pb.LANE_SUBTYPE_ROAD] = 1.0  # enum order
    return attr


@dataclass(frozen=True)
class ArcLengths:
    """Per-point arc length along its lane and the lanes' piece counts (see `arc_lengths`)."""

    lane: np.ndarray  # (N,) lane index of each point
    starts: np.ndarray  # (M,) index of each lane's first point
    local: np.ndarray  # (N,) arc length within the lane (metres)
    total: np.ndarray  # (M,) lane lengths
    pieces: np.ndarray  # (M,) pieces of at most LANE_MAX_LENGTH per lane (>= 1)


def arc_lengths(points: np.ndarray, counts: np.ndarray) -> ArcLengths:
    """Arc lengths of all lanes at once; points (N, 2) concatenated, counts (M,) points per lane (>= 2)."""
    lane = np.repeat(np.arange(len(counts)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    seg = np.concatenate([[0.0], seg])
    seg[starts] = 0.0  # no segment across lanes
    cum = np.cumsum(seg)
    local = cum - cum[starts][lane]
    total = local[starts + counts - 1]
    pieces = np.maximum(1, np.ceil(total / io_spec.LANE_MAX_LENGTH - 1e-9)).astype(np.int64)
    return ArcLengths(lane, starts, local, total, pieces)


def cut_and_resample(
    points: np.ndarray, counts: np.ndarray, arc: ArcLengths | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Cut each polyline into equal pieces of at most LANE_MAX_LENGTH and resample each to P points.

    Same result as `model.data.polyline.cut_and_resample` per lane, for all lanes at once.

    Args:
        points: (N, 2) all lanes' points concatenated; counts: (M,) points per lane (>= 2 each);
        arc: `arc_lengths(points, counts)` when already computed (e.g. to check the piece count first).

    Returns:
        pieces (Q, P, 2) and lane index of each piece (Q,).
    """
    a = arc or arc_lengths(points, counts)
    lane, starts, local, total, n_pieces = a.lane, a.starts, a.local, a.total, a.pieces
    piece_lane = np.repeat(np.arange(len(counts)), n_pieces)
    piece_idx = np.arange(len(piece_lane)) - np.repeat(np.cumsum(n_pieces) - n_pieces, n_pieces)
    step = (total / n_pieces)[piece_lane]
    s = (piece_idx * step)[:, None] + np.linspace(0.0, 1.0, P)[None, :] * step[:, None]  # (Q, P)
    base = np.concatenate([[0.0], np.cumsum(total + 1.0)[:-1]])  # lanes 1 m apart on a global axis
    key = local + base[lane]
    q = s + base[piece_lane][:, None]
    lo = starts[piece_lane][:, None]
    hi = (starts + counts - 2)[piece_lane][:, None]
    idx = np.clip(np.searchsorted(key, q, side="right") - 1, lo, hi)
    span = key[idx + 1] - key[idx]
    t = np.clip(np.divide(q - key[idx], span, out=np.zeros_like(q), where=span > 0), 0.0, 1.0)
    out = points[idx] + t[..., None] * (points[idx + 1] - points[idx])
    return out, piece_lane


def decode_scene(
    scene: pb.Scene, index: int, need_modes: bool, need_history: bool, lane_cache: LaneCache | None = None
) -> SceneArrays:
    """Validate and decode `scenes[index]`; raises Invalid with field paths. With a `lane_cache`, lanes whose
    bytes decoded before are reused (read-only arrays)."""
    path = f"scenes[{index}]"
    check_probs(scene.mode_probs, f"{path}.mode_probs")
    cols = wire.scene_columns(scene)
    ids, pose, modes, hist_xy, hist_mask = _agents(cols, path, need_modes, need_history)
    lanes, lane_attr = _cached_lanes(scene, cols.lanes, path, lane_cache)
    return SceneArrays(ids, pose, modes, hist_xy, hist_mask, lanes, lane_attr)


def collate(scenes: Sequence[SceneArrays]) -> dict[str, np.ndarray]:
    """Padded contract inputs for B scenes (A, L = the largest counts, at least 1); modes if present."""
    b = len(scenes)
    a = max(s.num_agents for s in scenes)
    n_lanes = max(1, max(len(s.lanes) for s in scenes))
    out = {
        "pose": np.zeros((b, a, 3), np.float32),
        "agent_mask": np.zeros((b, a), bool),
        "hist_xy": np.zeros((b, a, H, 2), np.float32),
        "hist_mask": np.zeros((b, a, H), bool),
        "lanes": np.zeros((b, n_lanes, P, 2), np.float32),
        "lane_attr": np.zeros((b, n_lanes, C), np.float32),
        "lane_mask": np.zeros((b, n_lanes), bool),
    }
    with_modes = scenes[0].modes is not None
    if with_modes:
        out["modes"] = np.zeros((b, a, K, T, 2), np.float32)
    for i, s in enumerate(scenes):
        n, m = s.num_agents, len(s.lanes)
        out["pose"][i, :n] = s.pose
        out["agent_mask"][i, :n] = True
        out["hist_xy"][i, :n] = s.hist_xy
        out["hist_mask"][i, :n] = s.hist_mask
        out["lanes"][i, :m] = s.lanes
        out["lane_attr"][i, :m] = s.lane_attr
        out["lane_mask"][i, :m] = True
        if with_modes:
            out["modes"][i, :n] = s.modes
    return out


def status(code: int, message: str = "", violations: Sequence[tuple[str, str]] = ()) -> pb.Status:
    return pb.Status(
        code=code,
        message=message,
        violations=[pb.FieldViolation(field=f, description=d) for f, d in violations],
    )


def encode_result(
    res: pb.SceneResult, ids: np.ndarray, refined: np.ndarray, baseline: np.ndarray | None = None
) -> None:
    """Fill `res` with one AgentResult per agent; refined/baseline (A, K, T, 2) (written as wire bytes)."""
    res.MergeFromString(wire.scene_result_agents(ids, refined, baseline))
