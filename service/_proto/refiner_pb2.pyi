from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class LaneSubtype(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    LANE_SUBTYPE_UNSPECIFIED: _ClassVar[LaneSubtype]
    LANE_SUBTYPE_ROAD: _ClassVar[LaneSubtype]
    LANE_SUBTYPE_HIGHWAY: _ClassVar[LaneSubtype]
    LANE_SUBTYPE_OTHER: _ClassVar[LaneSubtype]
LANE_SUBTYPE_UNSPECIFIED: LaneSubtype
LANE_SUBTYPE_ROAD: LaneSubtype
LANE_SUBTYPE_HIGHWAY: LaneSubtype
LANE_SUBTYPE_OTHER: LaneSubtype

class Status(_message.Message):
    __slots__ = ("code", "message", "violations")
    CODE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    VIOLATIONS_FIELD_NUMBER: _ClassVar[int]
    code: int
    message: str
    violations: _containers.RepeatedCompositeFieldContainer[FieldViolation]
    def __init__(self, code: _Optional[int] = ..., message: _Optional[str] = ..., violations: _Optional[_Iterable[_Union[FieldViolation, _Mapping]]] = ...) -> None: ...

class FieldViolation(_message.Message):
    __slots__ = ("field", "description")
    FIELD_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTION_FIELD_NUMBER: _ClassVar[int]
    field: str
    description: str
    def __init__(self, field: _Optional[str] = ..., description: _Optional[str] = ...) -> None: ...

class Agent(_message.Message):
    __slots__ = ("id", "x", "y", "heading", "history_xy", "history_valid", "modes_xy", "mode_probs", "length", "width")
    ID_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    HEADING_FIELD_NUMBER: _ClassVar[int]
    HISTORY_XY_FIELD_NUMBER: _ClassVar[int]
    HISTORY_VALID_FIELD_NUMBER: _ClassVar[int]
    MODES_XY_FIELD_NUMBER: _ClassVar[int]
    MODE_PROBS_FIELD_NUMBER: _ClassVar[int]
    LENGTH_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    id: int
    x: float
    y: float
    heading: float
    history_xy: _containers.RepeatedScalarFieldContainer[float]
    history_valid: _containers.RepeatedScalarFieldContainer[bool]
    modes_xy: _containers.RepeatedScalarFieldContainer[float]
    mode_probs: _containers.RepeatedScalarFieldContainer[float]
    length: float
    width: float
    def __init__(self, id: _Optional[int] = ..., x: _Optional[float] = ..., y: _Optional[float] = ..., heading: _Optional[float] = ..., history_xy: _Optional[_Iterable[float]] = ..., history_valid: _Optional[_Iterable[bool]] = ..., modes_xy: _Optional[_Iterable[float]] = ..., mode_probs: _Optional[_Iterable[float]] = ..., length: _Optional[float] = ..., width: _Optional[float] = ...) -> None: ...

class Lane(_message.Message):
    __slots__ = ("points_xy", "width", "one_way", "intersection", "subtype")
    POINTS_XY_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    ONE_WAY_FIELD_NUMBER: _ClassVar[int]
    INTERSECTION_FIELD_NUMBER: _ClassVar[int]
    SUBTYPE_FIELD_NUMBER: _ClassVar[int]
    points_xy: _containers.RepeatedScalarFieldContainer[float]
    width: float
    one_way: bool
    intersection: bool
    subtype: LaneSubtype
    def __init__(self, points_xy: _Optional[_Iterable[float]] = ..., width: _Optional[float] = ..., one_way: _Optional[bool] = ..., intersection: _Optional[bool] = ..., subtype: _Optional[_Union[LaneSubtype, str]] = ...) -> None: ...

class Scene(_message.Message):
    __slots__ = ("scene_id", "agents", "lanes", "mode_probs")
    SCENE_ID_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    LANES_FIELD_NUMBER: _ClassVar[int]
    MODE_PROBS_FIELD_NUMBER: _ClassVar[int]
    scene_id: str
    agents: _containers.RepeatedCompositeFieldContainer[Agent]
    lanes: _containers.RepeatedCompositeFieldContainer[Lane]
    mode_probs: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, scene_id: _Optional[str] = ..., agents: _Optional[_Iterable[_Union[Agent, _Mapping]]] = ..., lanes: _Optional[_Iterable[_Union[Lane, _Mapping]]] = ..., mode_probs: _Optional[_Iterable[float]] = ...) -> None: ...

class RefineRequest(_message.Message):
    __slots__ = ("scenes",)
    SCENES_FIELD_NUMBER: _ClassVar[int]
    scenes: _containers.RepeatedCompositeFieldContainer[Scene]
    def __init__(self, scenes: _Optional[_Iterable[_Union[Scene, _Mapping]]] = ...) -> None: ...

class AgentResult(_message.Message):
    __slots__ = ("id", "refined_xy", "baseline_xy")
    ID_FIELD_NUMBER: _ClassVar[int]
    REFINED_XY_FIELD_NUMBER: _ClassVar[int]
    BASELINE_XY_FIELD_NUMBER: _ClassVar[int]
    id: int
    refined_xy: _containers.RepeatedScalarFieldContainer[float]
    baseline_xy: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, id: _Optional[int] = ..., refined_xy: _Optional[_Iterable[float]] = ..., baseline_xy: _Optional[_Iterable[float]] = ...) -> None: ...

class SceneResult(_message.Message):
    __slots__ = ("scene_id", "status", "agents", "mode_probs")
    SCENE_ID_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    MODE_PROBS_FIELD_NUMBER: _ClassVar[int]
    scene_id: str
    status: Status
    agents: _containers.RepeatedCompositeFieldContainer[AgentResult]
    mode_probs: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, scene_id: _Optional[str] = ..., status: _Optional[_Union[Status, _Mapping]] = ..., agents: _Optional[_Iterable[_Union[AgentResult, _Mapping]]] = ..., mode_probs: _Optional[_Iterable[float]] = ...) -> None: ...

class ModelVersion(_message.Message):
    __slots__ = ("name", "version", "sha256")
    NAME_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    SHA256_FIELD_NUMBER: _ClassVar[int]
    name: str
    version: str
    sha256: str
    def __init__(self, name: _Optional[str] = ..., version: _Optional[str] = ..., sha256: _Optional[str] = ...) -> None: ...

class RefineResponse(_message.Message):
    __slots__ = ("results", "refiner")
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    REFINER_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[SceneResult]
    refiner: ModelVersion
    def __init__(self, results: _Optional[_Iterable[_Union[SceneResult, _Mapping]]] = ..., refiner: _Optional[_Union[ModelVersion, _Mapping]] = ...) -> None: ...

class PredictRequest(_message.Message):
    __slots__ = ("scenes",)
    SCENES_FIELD_NUMBER: _ClassVar[int]
    scenes: _containers.RepeatedCompositeFieldContainer[Scene]
    def __init__(self, scenes: _Optional[_Iterable[_Union[Scene, _Mapping]]] = ...) -> None: ...

class PredictResponse(_message.Message):
    __slots__ = ("results", "baseline", "refiner")
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    BASELINE_FIELD_NUMBER: _ClassVar[int]
    REFINER_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[SceneResult]
    baseline: ModelVersion
    refiner: ModelVersion
    def __init__(self, results: _Optional[_Iterable[_Union[SceneResult, _Mapping]]] = ..., baseline: _Optional[_Union[ModelVersion, _Mapping]] = ..., refiner: _Optional[_Union[ModelVersion, _Mapping]] = ...) -> None: ...

class GetModelInfoRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class GetModelInfoResponse(_message.Message):
    __slots__ = ("history_steps", "future_steps", "dt_s", "num_modes", "tt_radius_m", "tl_radius_m", "lane_max_length_m", "lane_points", "max_agents", "max_lanes", "max_scenes_per_request", "max_message_bytes", "baseline", "refiner", "onnxruntime_version", "max_agents_per_request", "max_agent_lane_pairs_per_request", "max_lane_points_per_scene", "max_abs_coordinate_m")
    HISTORY_STEPS_FIELD_NUMBER: _ClassVar[int]
    FUTURE_STEPS_FIELD_NUMBER: _ClassVar[int]
    DT_S_FIELD_NUMBER: _ClassVar[int]
    NUM_MODES_FIELD_NUMBER: _ClassVar[int]
    TT_RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    TL_RADIUS_M_FIELD_NUMBER: _ClassVar[int]
    LANE_MAX_LENGTH_M_FIELD_NUMBER: _ClassVar[int]
    LANE_POINTS_FIELD_NUMBER: _ClassVar[int]
    MAX_AGENTS_FIELD_NUMBER: _ClassVar[int]
    MAX_LANES_FIELD_NUMBER: _ClassVar[int]
    MAX_SCENES_PER_REQUEST_FIELD_NUMBER: _ClassVar[int]
    MAX_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    BASELINE_FIELD_NUMBER: _ClassVar[int]
    REFINER_FIELD_NUMBER: _ClassVar[int]
    ONNXRUNTIME_VERSION_FIELD_NUMBER: _ClassVar[int]
    MAX_AGENTS_PER_REQUEST_FIELD_NUMBER: _ClassVar[int]
    MAX_AGENT_LANE_PAIRS_PER_REQUEST_FIELD_NUMBER: _ClassVar[int]
    MAX_LANE_POINTS_PER_SCENE_FIELD_NUMBER: _ClassVar[int]
    MAX_ABS_COORDINATE_M_FIELD_NUMBER: _ClassVar[int]
    history_steps: int
    future_steps: int
    dt_s: float
    num_modes: int
    tt_radius_m: float
    tl_radius_m: float
    lane_max_length_m: float
    lane_points: int
    max_agents: int
    max_lanes: int
    max_scenes_per_request: int
    max_message_bytes: int
    baseline: ModelVersion
    refiner: ModelVersion
    onnxruntime_version: str
    max_agents_per_request: int
    max_agent_lane_pairs_per_request: int
    max_lane_points_per_scene: int
    max_abs_coordinate_m: float
    def __init__(self, history_steps: _Optional[int] = ..., future_steps: _Optional[int] = ..., dt_s: _Optional[float] = ..., num_modes: _Optional[int] = ..., tt_radius_m: _Optional[float] = ..., tl_radius_m: _Optional[float] = ..., lane_max_length_m: _Optional[float] = ..., lane_points: _Optional[int] = ..., max_agents: _Optional[int] = ..., max_lanes: _Optional[int] = ..., max_scenes_per_request: _Optional[int] = ..., max_message_bytes: _Optional[int] = ..., baseline: _Optional[_Union[ModelVersion, _Mapping]] = ..., refiner: _Optional[_Union[ModelVersion, _Mapping]] = ..., onnxruntime_version: _Optional[str] = ..., max_agents_per_request: _Optional[int] = ..., max_agent_lane_pairs_per_request: _Optional[int] = ..., max_lane_points_per_scene: _Optional[int] = ..., max_abs_coordinate_m: _Optional[float] = ...) -> None: ...
