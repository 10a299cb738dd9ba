"""The one source of every constant and of the ONNX tensor contract (torch-free).

Imported by the data pipeline, the networks, the exporter and the service. The service checks the loaded
ONNX models against `BASELINE_CONTRACT` / `REFINER_CONTRACT` at start.

Frames and units: all tensors are in one *scene frame* (metres, a translation of the map frame; no
rotation), headings in radians, time steps 0.1 s apart. Axis names: B scenes, A agents, K joint modes
(mode k of every agent forms one predicted world), H observed steps (present is the last), T future steps,
L lanes, P points per lane.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

# --- time --------------------------------------------------------------------------------------------
DT: Final[float] = 0.1  # seconds between steps (10 Hz)
HIST_STEPS: Final[int] = 10  # observed steps including the present (INTERACTION)
FUT_STEPS: Final[int] = 30  # predicted steps (INTERACTION)
WINDOW_STRIDE: Final[int] = 10  # frames between window starts
MIN_SCORED_AGENTS: Final[int] = 2  # windows with fewer scored agents are dropped

# --- modes -------------------------------------------------------------------------------------------
NUM_MODES: Final[int] = 6

# --- lanes -------------------------------------------------------------------------------------------
LANE_MAX_LENGTH: Final[float] = 20.0  # metres; longer centerlines are cut into pieces of at most this
LANE_POINTS: Final[int] = 10  # points per lane piece (about 2 m spacing at the maximum length)
LANE_ATTRS: Final[tuple[str, ...]] = (
    "width",  # metres, mean distance between the left and right bounds
    "one_way",  # 1.0 if the lanelet is one-way
    "intersection",  # 1.0 if the lanelet lies in an intersection area (conflicting lanelets / virtual bounds)
    "subtype_road",  # one-hot lanelet subtype
    "subtype_highway",
    "subtype_other",
)
LANE_ATTR_DIM: Final[int] = len(LANE_ATTRS)
LANE_WIDTH, LANE_ONE_WAY, LANE_INTERSECTION = (LANE_ATTRS.index(n) for n in ("width", "one_way", "intersection"))
LANE_SUBTYPES: Final[slice] = slice(LANE_ATTRS.index("subtype_road"), LANE_ATTRS.index("subtype_other") + 1)
SCENE_LANE_RADIUS: Final[float] = 60.0  # metres; lanes with a point this close to an agent's present position
MAX_SCENE_LANES: Final[int] = 256  # cap on lanes stored per scene (nearest first)

# --- neighbourhoods reported by GetModelInfo (paper defaults; the refiner's other hyper-parameters are in
# model/refiner/config.py) ----------------------------------------------------------------------------------
TT_RADIUS: Final[float] = 50.0  # trajectory-trajectory radius tau_a, metres
TL_RADIUS: Final[float] = 10.0  # trajectory-lane radius tau_l, metres

# --- service limits ----------------------------------------------------------------------------------
MAX_AGENTS: Final[int] = 128  # per scene
MAX_LANES: Final[int] = 1024  # per scene
MAX_SCENES_PER_REQUEST: Final[int] = 64
# The refiner's cost grows with agents (agent-agent attention) and agent-lane pairs; these two bound the work one
# request can ask for (the README's reliability section gives the measured time of a request at both limits).
MAX_AGENTS_PER_REQUEST: Final[int] = 1024  # all scenes together (e.g. 8 scenes of 128 agents)
MAX_AGENT_LANE_PAIRS_PER_REQUEST: Final[int] = 262_144  # sum over scenes of agents x lane pieces
MAX_LANE_POINTS_PER_SCENE: Final[int] = 65_536  # polyline points sent, before cutting and resampling
MAX_ABS_COORD: Final[float] = 1.0e5  # metres; beyond, not a scene frame in metres (and float32 loses cm)
MAX_SIZE_M: Final[float] = 100.0  # agent length / width and lane width upper bound (metres, exclusive of 0)
DEFAULT_LANE_WIDTH: Final[float] = 3.5  # metres, when a lane has no width
MAX_MESSAGE_BYTES: Final[int] = 32 * 1024 * 1024  # gRPC messages both ways; holds the worst legal request

# --- ONNX contract -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TensorSpec:
    """One named tensor: dtype and axes (a str is a dynamic axis name, an int a fixed size)."""

    name: str
    dtype: str  # numpy dtype name: "float32" or "bool"
    axes: tuple[str | int, ...]


@dataclass(frozen=True)
class ModelContract:
    """The inputs and outputs an exported model must have, in order."""

    name: str
    inputs: tuple[TensorSpec, ...]
    outputs: tuple[TensorSpec, ...]

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.inputs)

    def feeds(self, arrays: Mapping[str, Any], **extra: Any) -> dict[str, Any]:
        """The model's inputs, by contract name, from a larger mapping (e.g. `SceneBatch.as_dict()`) plus
        `extra` (e.g. modes=...); KeyError names a missing input."""
        merged = {**arrays, **extra}
        missing = [n for n in self.input_names if n not in merged]
        if missing:
            raise KeyError(f"{self.name}: missing inputs {missing}")
        return {n: merged[n] for n in self.input_names}

    def dynamic_axes(self) -> dict[str, dict[int, str]]:
        """`torch.onnx.export` style dynamic-axes map for every tensor."""
        return {
            t.name: {i: a for i, a in enumerate(t.axes) if isinstance(a, str)} for t in (*self.inputs, *self.outputs)
        }


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file: what a model's sidecar records and the service checks before loading it."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


_LANES = (
    TensorSpec("lanes", "float32", ("B", "L", LANE_POINTS, 2)),
    TensorSpec("lane_attr", "float32", ("B", "L", LANE_ATTR_DIM)),
    TensorSpec("lane_mask", "bool", ("B", "L")),
)
_AGENTS = (
    TensorSpec("pose", "float32", ("B", "A", 3)),  # present x, y, heading
    TensorSpec("agent_mask", "bool", ("B", "A")),
)

_HISTORY = (
    TensorSpec("hist_xy", "float32", ("B", "A", HIST_STEPS, 2)),  # oldest first, the last step is the present
    TensorSpec("hist_mask", "bool", ("B", "A", HIST_STEPS)),  # only the present valid = history unknown
)

BASELINE_CONTRACT: Final[ModelContract] = ModelContract(
    name="baseline",
    inputs=(*_HISTORY, *_AGENTS, *_LANES),
    outputs=(
        TensorSpec("modes", "float32", ("B", "A", NUM_MODES, FUT_STEPS, 2)),
        TensorSpec("mode_logits", "float32", ("B", NUM_MODES)),
    ),
)

REFINER_CONTRACT: Final[ModelContract] = ModelContract(
    name="refiner",
    inputs=(
        TensorSpec("modes", "float32", ("B", "A", NUM_MODES, FUT_STEPS, 2)),
        *_HISTORY,
        *_AGENTS,
        *_LANES,
    ),
    outputs=(TensorSpec("refined", "float32", ("B", "A", NUM_MODES, FUT_STEPS, 2)),),
)
