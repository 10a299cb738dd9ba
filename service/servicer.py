"""RefinerService adapter: parse -> validate/decode -> micro-batcher -> encode; errors -> status codes in one place.

Requests are parsed by a tolerant deserializer (`add_to_server`): bytes that are not a valid message (truncated,
bit-flipped, invalid UTF-8 in a string) reach the handler as `Unparsable` and are answered INVALID_ARGUMENT
instead of the library's UNKNOWN. Order per request: ready? -> queue full? (RESOURCE_EXHAUSTED before any
decoding) -> scene count and request size limits -> per-scene decode (on a worker thread for large requests)
-> batcher -> encode.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Coroutine, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any, cast

import grpc
import onnxruntime as ort
from google.protobuf.message import DecodeError

from model import io_spec
from service import codec
from service import metrics as m
from service._proto import refiner_pb2 as pb
from service.auth import allowed
from service.batcher import MicroBatcher
from service.engine import Engine, ModelMeta
from service.errors import ServiceError
from service.lane_cache import LaneCache
from service.pipeline import SceneOutput

OK, INVALID, INTERNAL = (
    grpc.StatusCode.OK.value[0],
    grpc.StatusCode.INVALID_ARGUMENT.value[0],
    grpc.StatusCode.INTERNAL.value[0],
)
NO_DEADLINE_S = 1.0e6  # time_remaining() above this means "no deadline"
DEADLINE_SLACK_S = 0.005  # a cancellation this close to the deadline is the deadline firing
INLINE_DECODE_BYTES = 256 * 1024  # larger requests are decoded on a worker thread, off the event loop


@dataclass(frozen=True)
class Unparsable:
    """What the tolerant deserializer hands over for bytes that are not a valid request message."""

    error: str


def _tolerant(message_type: Any) -> Callable[[bytes], Any]:
    def parse(data: bytes) -> Any:
        try:
            return message_type.FromString(data)
        except (DecodeError, ValueError, UnicodeDecodeError) as e:
            return Unparsable(str(e) or type(e).__name__)

    return parse


def add_to_server(servicer: RefinerServicer, server: grpc.aio.Server) -> None:
    """Register RefinerService like the generated `add_RefinerServiceServicer_to_server`, but with tolerant
    request parsing for Refine and Predict."""
    handlers = {
        "Refine": grpc.unary_unary_rpc_method_handler(
            servicer.Refine, _tolerant(pb.RefineRequest), pb.RefineResponse.SerializeToString
        ),
        "Predict": grpc.unary_unary_rpc_method_handler(
            servicer.Predict, _tolerant(pb.PredictRequest), pb.PredictResponse.SerializeToString
        ),
        "GetModelInfo": grpc.unary_unary_rpc_method_handler(
            servicer.GetModelInfo, pb.GetModelInfoRequest.FromString, pb.GetModelInfoResponse.SerializeToString
        ),
    }
    name = pb.DESCRIPTOR.services_by_name["RefinerService"].full_name
    server.add_generic_rpc_handlers((grpc.method_handlers_generic_handler(name, handlers),))
    server.add_registered_method_handlers(name, handlers)


@dataclass
class ServingState:
    """What the servicer needs; filled by the server once models are loaded and warmed."""

    max_message_bytes: int
    decoder: Executor | None = None  # thread for decoding large requests (None: always inline)
    client_allow: frozenset[str] = frozenset()  # mTLS identities allowed to call (empty: any)
    lane_cache: LaneCache | None = None  # decoded lanes by their bytes (None: decode every scene's lanes)
    engine: Engine | None = None
    refine: MicroBatcher | None = None
    predict: MicroBatcher | None = None
    accepting: bool = False  # ready and not draining
    inflight: int = 0
    idle: asyncio.Event = field(default_factory=asyncio.Event)

    def enter(self) -> None:
        self.inflight += 1
        self.idle.clear()
        m.INFLIGHT.inc()

    def leave(self) -> None:
        self.inflight -= 1
        m.INFLIGHT.dec()
        if self.inflight == 0:
            self.idle.set()


def _version(meta: ModelMeta) -> pb.ModelVersion:
    return pb.ModelVersion(name=meta.name, version=meta.version, sha256=meta.sha256)


def _remaining(context: grpc.aio.ServicerContext) -> float | None:
    left = context.time_remaining()
    return None if left is None or left > NO_DEADLINE_S else max(0.0, left)


class RefinerServicer:
    def __init__(self, state: ServingState) -> None:
        self.state = state

    async def Refine(self, request: pb.RefineRequest, context: grpc.aio.ServicerContext) -> pb.RefineResponse:
        return cast(pb.RefineResponse, await self._handle("Refine", context, self._scenes("Refine", request, context)))

    async def Predict(self, request: pb.PredictRequest, context: grpc.aio.ServicerContext) -> pb.PredictResponse:
        response = await self._handle("Predict", context, self._scenes("Predict", request, context))
        return cast(pb.PredictResponse, response)

    async def GetModelInfo(
        self, request: pb.GetModelInfoRequest, context: grpc.aio.ServicerContext
    ) -> pb.GetModelInfoResponse:
        return cast(pb.GetModelInfoResponse, await self._handle("GetModelInfo", context, self._model_info(context)))

    async def _model_info(self, context: grpc.aio.ServicerContext) -> tuple[pb.GetModelInfoResponse, list[int]]:
        eng = self.state.engine
        self._check_caller(context)
        if eng is None:
            raise ServiceError(grpc.StatusCode.UNAVAILABLE, "models not loaded yet")
        return pb.GetModelInfoResponse(
            history_steps=io_spec.HIST_STEPS,
            future_steps=io_spec.FUT_STEPS,
            dt_s=io_spec.DT,
            num_modes=io_spec.NUM_MODES,
            tt_radius_m=io_spec.TT_RADIUS,
            tl_radius_m=io_spec.TL_RADIUS,
            lane_max_length_m=io_spec.LANE_MAX_LENGTH,
            lane_points=io_spec.LANE_POINTS,
            max_agents=io_spec.MAX_AGENTS,
            max_lanes=io_spec.MAX_LANES,
            max_scenes_per_request=io_spec.MAX_SCENES_PER_REQUEST,
            max_agents_per_request=io_spec.MAX_AGENTS_PER_REQUEST,
            max_agent_lane_pairs_per_request=io_spec.MAX_AGENT_LANE_PAIRS_PER_REQUEST,
            max_lane_points_per_scene=io_spec.MAX_LANE_POINTS_PER_SCENE,
            max_abs_coordinate_m=io_spec.MAX_ABS_COORD,
            max_message_bytes=self.state.max_message_bytes,
            baseline=_version(eng.baseline.meta),
            refiner=_version(eng.refiner.meta),
            onnxruntime_version=ort.__version__,
        ), []

    async def _handle(
        self, method: str, context: grpc.aio.ServicerContext, serve: Coroutine[Any, Any, tuple[Any, list[int]]]
    ) -> Any:
        """Run one RPC's `serve` (-> response, agents per served scene): domain errors (ServiceError) become status
        codes and are counted here, for every method."""
        t0 = time.monotonic()
        code = grpc.StatusCode.OK
        agents: list[int] = []
        left = _remaining(context)
        deadline = None if left is None else t0 + left
        self.state.enter()
        try:
            response, agents = await serve
            return response
        except ServiceError as e:
            code = e.code
            if e.reason:
                m.REJECTIONS.labels(e.reason).inc()
            await context.abort(e.code, e.message)
        except asyncio.CancelledError:  # client cancelled, or its deadline fired while we waited
            expired = deadline is not None and time.monotonic() >= deadline - DEADLINE_SLACK_S
            code = grpc.StatusCode.DEADLINE_EXCEEDED if expired else grpc.StatusCode.CANCELLED
            m.REJECTIONS.labels("deadline" if expired else "cancelled").inc()
            raise
        finally:
            self.state.leave()
            elapsed = time.monotonic() - t0
            m.REQUESTS.labels(method, code.name).inc()
            m.REQUEST_LATENCY.labels(method).observe(elapsed)
            total = sum(agents)
            for n in agents:
                m.SCENE_LATENCY.labels(method, m.agent_bucket(n)).observe(elapsed * n / total)

    def _check_caller(self, context: grpc.aio.ServicerContext) -> None:
        if not allowed(context, self.state.client_allow):
            raise ServiceError(
                grpc.StatusCode.PERMISSION_DENIED, "client certificate identity not allowed", "permission_denied"
            )

    async def _scenes(self, method: str, request: Any, context: grpc.aio.ServicerContext) -> tuple[Any, list[int]]:
        """Refine / Predict: (response, agents per served scene)."""
        st = self.state
        self._check_caller(context)
        if not st.accepting or st.engine is None:
            raise ServiceError(grpc.StatusCode.UNAVAILABLE, "not ready (loading, warming up or draining)")
        if isinstance(request, Unparsable):
            raise ServiceError(
                grpc.StatusCode.INVALID_ARGUMENT, f"request is not a valid message: {request.error}", "invalid"
            )
        refine = method == "Refine"
        batcher = st.refine if refine else st.predict
        assert batcher is not None
        _check_request_size(request)  # first: an oversized request is refused, not counted as offered work
        batcher.arrive(len(request.scenes))  # counted as demand, shed before any decoding
        results: list[pb.SceneResult] = [pb.SceneResult(scene_id=s.scene_id) for s in request.scenes]
        if st.decoder is not None and request.ByteSize() > INLINE_DECODE_BYTES:
            loop = asyncio.get_running_loop()
            valid, where = await loop.run_in_executor(st.decoder, _decode_all, request, results, refine, st.lane_cache)
        else:
            valid, where = _decode_all(request, results, refine, st.lane_cache)
        _check_pairs(valid)
        outputs: Sequence[SceneOutput] = []
        if valid:
            outputs = await batcher.submit(valid, _remaining(context))
        eng = st.engine
        for i, arr, out in zip(where, valid, outputs, strict=True):
            _fill(results[i], arr, out, refine, eng)
        ok_agents = [a.num_agents for a, o in zip(valid, outputs, strict=True) if o.finite]
        if refine:
            return pb.RefineResponse(results=results, refiner=_version(eng.refiner.meta)), ok_agents
        return pb.PredictResponse(
            results=results, baseline=_version(eng.baseline.meta), refiner=_version(eng.refiner.meta)
        ), ok_agents


def _too_large(message: str) -> ServiceError:
    return ServiceError(grpc.StatusCode.INVALID_ARGUMENT, message, "too_large")


def _check_request_size(request: Any) -> None:
    """Scene count and total agents, from the parsed message alone (before decoding)."""
    n = len(request.scenes)
    if n == 0:
        raise ServiceError(grpc.StatusCode.INVALID_ARGUMENT, "scenes: at least one scene is required", "invalid")
    if n > io_spec.MAX_SCENES_PER_REQUEST:
        raise _too_large(f"scenes: {n} scenes > limit {io_spec.MAX_SCENES_PER_REQUEST}")
    agents = sum(len(s.agents) for s in request.scenes)
    if agents > io_spec.MAX_AGENTS_PER_REQUEST:
        raise _too_large(f"scenes: {agents} agents in all > limit {io_spec.MAX_AGENTS_PER_REQUEST} per request")


def _check_pairs(valid: Sequence[codec.SceneArrays]) -> None:
    pairs = sum(s.num_agents * len(s.lanes) for s in valid)
    if pairs > io_spec.MAX_AGENT_LANE_PAIRS_PER_REQUEST:
        raise _too_large(
            f"scenes: {pairs} agent x lane-piece pairs in all > limit "
            f"{io_spec.MAX_AGENT_LANE_PAIRS_PER_REQUEST} per request"
        )


def _decode_all(
    request: Any, results: list[pb.SceneResult], refine: bool, lane_cache: LaneCache | None = None
) -> tuple[list[codec.SceneArrays], list[int]]:
    """Decode every scene; invalid ones get their INVALID_ARGUMENT status in `results` (request order)."""
    valid: list[codec.SceneArrays] = []
    where: list[int] = []
    for i, scene in enumerate(request.scenes):
        try:
            valid.append(codec.decode_scene(scene, i, refine, not refine, lane_cache))
            where.append(i)
        except codec.Invalid as e:
            m.REJECTIONS.labels("invalid").inc()
            results[i].status.CopyFrom(codec.status(INVALID, str(e), e.violations))
    return valid, where


def _fill(res: pb.SceneResult, arr: codec.SceneArrays, out: SceneOutput, refine: bool, eng: Engine) -> None:
    if not out.finite:
        model = eng.refiner.meta if refine else eng.baseline.meta
        res.status.CopyFrom(
            codec.status(
                INTERNAL,
                f"non-finite model output (refiner {eng.refiner.meta.version}"
                f" {eng.refiner.meta.sha256[:12]}, {model.name} {model.version})",
            )
        )
        return
    res.status.code = OK
    codec.encode_result(res, arr.ids, out.refined, None if refine else out.baseline)
    if out.probs is not None:
        res.mode_probs.extend(out.probs.tolist())
