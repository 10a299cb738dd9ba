"""RefinerService adapter: validate/decode -> micro-batcher -> encode; errors -> status codes in one place."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import grpc
import onnxruntime as ort

from model import io_spec
from service import codec
from service import metrics as m
from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc
from service.batcher import MicroBatcher
from service.engine import Engine, ModelMeta
from service.errors import ServiceError
from service.pipeline import SceneOutput

OK, INVALID, INTERNAL = (
    grpc.StatusCode.OK.value[0],
    grpc.StatusCode.INVALID_ARGUMENT.value[0],
    grpc.StatusCode.INTERNAL.value[0],
)
NO_DEADLINE_S = 1.0e6  # time_remaining() above this means "no deadline"
DEADLINE_SLACK_S = 0.005  # a cancellation this close to the deadline is the deadline firing


@dataclass
class ServingState:
    """What the servicer needs; filled by the server once models are loaded and warmed."""

    max_message_bytes: int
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


class RefinerServicer(pb_grpc.RefinerServiceServicer):
    def __init__(self, state: ServingState) -> None:
        self.state = state

    async def Refine(self, request: pb.RefineRequest, context: grpc.aio.ServicerContext) -> pb.RefineResponse:
        return await self._handle("Refine", request, context)

    async def Predict(
        self, request: pb.PredictRequest, context: grpc.aio.ServicerContext
    ) -> pb.PredictResponse:
        return await self._handle("Predict", request, context)

    async def GetModelInfo(
        self, request: pb.GetModelInfoRequest, context: grpc.aio.ServicerContext
    ) -> pb.GetModelInfoResponse:
        eng = self.state.engine
        if eng is None:
            m.REQUESTS.labels("GetModelInfo", "UNAVAILABLE").inc()
            await context.abort(grpc.StatusCode.UNAVAILABLE, "models not loaded yet")
        m.REQUESTS.labels("GetModelInfo", "OK").inc()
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
            max_message_bytes=self.state.max_message_bytes,
            baseline=_version(eng.baseline.meta),
            refiner=_version(eng.refiner.meta),
            onnxruntime_version=ort.__version__,
        )

    async def _handle(self, method: str, request, context: grpc.aio.ServicerContext):  # noqa: ANN001
        t0 = time.monotonic()
        code = grpc.StatusCode.OK
        agents: list[int] = []
        left = _remaining(context)
        deadline = None if left is None else t0 + left
        self.state.enter()
        try:
            response, agents = await self._serve(method, request, context)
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

    async def _serve(self, method: str, request, context):  # noqa: ANN001
        st = self.state
        if not st.accepting or st.engine is None:
            raise ServiceError(grpc.StatusCode.UNAVAILABLE, "not ready (loading, warming up or draining)")
        n = len(request.scenes)
        if n == 0:
            raise ServiceError(
                grpc.StatusCode.INVALID_ARGUMENT, "scenes: at least one scene is required", "invalid"
            )
        if n > io_spec.MAX_SCENES_PER_REQUEST:
            raise ServiceError(
                grpc.StatusCode.INVALID_ARGUMENT,
                f"scenes: {n} scenes > limit {io_spec.MAX_SCENES_PER_REQUEST}",
                "too_large",
            )
        refine = method == "Refine"
        results: list[pb.SceneResult] = [pb.SceneResult(scene_id=s.scene_id) for s in request.scenes]
        valid: list[codec.SceneArrays] = []
        where: list[int] = []
        for i, scene in enumerate(request.scenes):
            try:
                valid.append(codec.decode_scene(scene, i, need_modes=refine, need_history=not refine))
                where.append(i)
            except codec.Invalid as e:
                m.REJECTIONS.labels("invalid").inc()
                results[i].status.CopyFrom(codec.status(INVALID, str(e), e.violations))
        outputs: Sequence[SceneOutput] = []
        if valid:
            batcher = st.refine if refine else st.predict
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
