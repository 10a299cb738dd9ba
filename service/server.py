"""grpc.aio server wiring and lifecycle: health, reflection (opt-in), TLS/mTLS, tokens, metrics, loading, drain.

Health service names (grpc.health.v1): "" and "srefiner.v1.RefinerService" are READINESS (NOT_SERVING
until both models are loaded, contract-checked and warmed; NOT_SERVING again as soon as draining
starts); "liveness" is SERVING once the server runs and stays SERVING while draining.

Shutdown (SIGTERM/SIGINT): readiness NOT_SERVING and srefiner_ready=0 -> wait drain_delay_s -> refuse new
RPCs with UNAVAILABLE -> wait (at most grace_s) for every accepted RPC to finish -> STATUS_FLUSH_S for the
last refusals to reach their clients -> server.stop(rest of grace) -> every health name NOT_SERVING.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import os
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from wsgiref.simple_server import WSGIServer

import grpc
import onnxruntime as ort
from grpc_health.v1 import health, health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection

from service import metrics as m
from service._proto import refiner_pb2 as pb
from service.auth import TokenCheck, TokenInterceptor, read_tokens
from service.batcher import BatchLimits, MicroBatcher, WorkerPool
from service.config import MAX_NICE, ServiceConfig
from service.engine import Engine
from service.lane_cache import LaneCache
from service.pipeline import predict_batch, refine_batch
from service.servicer import RefinerServicer, ServingState, add_to_server

log = logging.getLogger("srefiner.service")
SERVICE_NAME = pb.DESCRIPTOR.services_by_name["RefinerService"].full_name
READINESS_NAMES = ("", SERVICE_NAME)
LIVENESS_NAME = "liveness"
SERVING = health_pb2.HealthCheckResponse.SERVING
NOT_SERVING = health_pb2.HealthCheckResponse.NOT_SERVING
STATUS_FLUSH_S = 0.2  # between refusing new work and stopping the server


def _credentials(cfg: ServiceConfig) -> grpc.ServerCredentials:
    assert cfg.tls_key is not None and cfg.tls_cert is not None  # ServiceConfig checks that they come together
    key, cert = Path(cfg.tls_key).read_bytes(), Path(cfg.tls_cert).read_bytes()
    ca = Path(cfg.tls_client_ca).read_bytes() if cfg.tls_client_ca else None
    return grpc.ssl_server_credentials([(key, cert)], root_certificates=ca, require_client_auth=ca is not None)


def nicer_thread(delta: int) -> None:
    """Raise the calling thread's nice value by `delta` (at most MAX_NICE): the inference executor's initializer.

    Linux only (there a thread has its own nice value, addressed by its native id); elsewhere, or if the kernel
    refuses, the thread keeps its priority and a warning says so. Raising a nice value needs no privilege."""
    if delta <= 0:
        return
    if not sys.platform.startswith("linux"):
        log.warning("worker_nice=%d ignored: per-thread priorities need Linux", delta)
        return
    tid = threading.get_native_id()
    try:
        os.setpriority(os.PRIO_PROCESS, tid, min(MAX_NICE, os.getpriority(os.PRIO_PROCESS, tid) + delta))
    except OSError as e:
        log.warning("worker_nice=%d not applied: %s", delta, e)


class RefinerServer:
    """One serving process. `await start()` returns once listening; models load in the background."""

    def __init__(self, cfg: ServiceConfig) -> None:
        self.cfg = cfg
        self.executor = ThreadPoolExecutor(
            cfg.inference_workers, "srefiner-infer", initializer=nicer_thread, initargs=(cfg.worker_nice,)
        )
        self.decoder = ThreadPoolExecutor(1, thread_name_prefix="srefiner-decode")
        self.state = ServingState(
            max_message_bytes=cfg.max_message_bytes,
            decoder=self.decoder,
            client_allow=cfg.client_allow,
            lane_cache=LaneCache(cfg.lane_cache) if cfg.lane_cache else None,
        )
        self.health = health.aio.HealthServicer()
        self.port = 0
        self.health_port: int | None = None
        self._health_server: grpc.aio.Server | None = None
        self.metrics_port: int | None = None
        self._metrics_server: WSGIServer | None = None
        self._server: grpc.aio.Server | None = None
        self._loading: asyncio.Task[None] | None = None
        self._stopped = asyncio.Event()

    async def start(self) -> int:
        cfg = self.cfg
        opts = [
            ("grpc.max_receive_message_length", cfg.max_message_bytes),
            ("grpc.max_send_message_length", cfg.max_message_bytes),
            ("grpc.so_reuseport", 1 if cfg.reuse_port else 0),
            ("grpc.max_concurrent_streams", cfg.max_concurrent_streams),
        ]
        if cfg.max_connection_age_s > 0:
            opts += [
                ("grpc.max_connection_age_ms", int(cfg.max_connection_age_s * 1e3)),
                ("grpc.max_connection_age_grace_ms", int(cfg.max_connection_age_grace_s * 1e3)),
            ]
        interceptors = [TokenInterceptor(TokenCheck(read_tokens(cfg.token_file)))] if cfg.token_file else []
        self._server = server = grpc.aio.server(options=opts, interceptors=interceptors)
        add_to_server(RefinerServicer(self.state), server)
        health_pb2_grpc.add_HealthServicer_to_server(self.health, server)
        if cfg.reflection:
            reflection.enable_server_reflection((SERVICE_NAME, health.SERVICE_NAME, reflection.SERVICE_NAME), server)
        address = f"{cfg.host}:{cfg.port}"
        self.port = server.add_secure_port(address, _credentials(cfg)) if cfg.tls else server.add_insecure_port(address)
        for name in READINESS_NAMES:
            await self.health.set(name, NOT_SERVING)
        m.READY.set(0)
        await server.start()
        if cfg.health_port >= 0:  # plaintext, health only: for kubelet probes when the main port needs TLS/tokens
            self._health_server = grpc.aio.server(options=[("grpc.so_reuseport", 0)])
            health_pb2_grpc.add_HealthServicer_to_server(self.health, self._health_server)
            self.health_port = self._health_server.add_insecure_port(f"{cfg.host}:{cfg.health_port}")
            await self._health_server.start()
        await self.health.set(LIVENESS_NAME, SERVING)
        if cfg.metrics_port >= 0:
            self._metrics_server, self.metrics_port = m.serve_metrics(cfg.metrics_host or cfg.host, cfg.metrics_port)
        self._loading = asyncio.get_running_loop().create_task(self._load())
        log.info("listening on %s:%d (metrics %s)", cfg.host, self.port, self.metrics_port)
        return self.port

    async def wait_ready(self) -> None:
        """Wait for model loading and warm-up (re-raises a loading failure)."""
        assert self._loading is not None
        await self._loading

    async def _load(self) -> None:
        cfg = self.cfg
        loop = asyncio.get_running_loop()
        t0 = time.monotonic()
        engine = await loop.run_in_executor(
            self.executor, Engine.load, cfg.model_dir, cfg.intra_op_threads, cfg.inter_op_threads
        )
        if cfg.warmup:
            await loop.run_in_executor(self.executor, engine.warm_up)
        for model in (engine.baseline, engine.refiner):
            meta = model.meta
            m.MODEL_INFO.labels(
                meta.name,
                meta.version,
                meta.sha256,
                ort.__version__,
                str(cfg.intra_op_threads),
                str(cfg.inter_op_threads),
            ).set(1)
        limits = BatchLimits(
            cfg.max_batch_scenes,
            cfg.max_batch_agents,
            cfg.max_queue_delay_ms / 1e3,
            cfg.max_queue,
            cfg.inference_workers,
            cfg.max_queue_wait_ms / 1e3,
            cfg.overload_queue_wait_ms / 1e3,
            cfg.max_batch_padding,
        )
        st = self.state
        st.engine = engine
        pool = WorkerPool(self.executor, cfg.inference_workers)  # both models share the workers
        st.refine = MicroBatcher("refiner", functools.partial(refine_batch, engine), pool, limits)
        st.predict = MicroBatcher("baseline", functools.partial(predict_batch, engine), pool, limits)
        st.refine.start()
        st.predict.start()
        st.accepting = True
        for name in READINESS_NAMES:
            await self.health.set(name, SERVING)
        m.READY.set(1)
        log.info("models loaded and warmed in %.2f s; ready", time.monotonic() - t0)

    async def stop(self) -> None:
        """Drain and stop (idempotent). See the module docstring for the order."""
        if self._stopped.is_set() or self._server is None:
            return
        self._stopped.set()
        t0 = time.monotonic()
        cfg, st = self.cfg, self.state
        for name in READINESS_NAMES:
            await self.health.set(name, NOT_SERVING)
        m.READY.set(0)
        await asyncio.sleep(cfg.drain_delay_s)
        st.accepting = False
        if self._loading and not self._loading.done():
            self._loading.cancel()
        if st.inflight:
            try:
                await asyncio.wait_for(st.idle.wait(), max(0.0, cfg.grace_s - (time.monotonic() - t0)))
            except TimeoutError:
                log.warning("grace period over with %d RPCs in flight", st.inflight)
        # Refusals (UNAVAILABLE) leave the handler before their status is on the wire; stopping at once would
        # cancel them (CANCELLED, which clients do not retry): give the last ones time to flush.
        await asyncio.sleep(STATUS_FLUSH_S)
        await self._server.stop(max(0.0, cfg.grace_s - (time.monotonic() - t0)))
        await self.health.enter_graceful_shutdown()
        if self._health_server is not None:
            await self._health_server.stop(0)
        for b in (st.refine, st.predict):
            if b is not None:
                await b.close()
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.decoder.shutdown(wait=False, cancel_futures=True)
        if self._metrics_server is not None:
            m.stop_metrics(self._metrics_server)
        log.info("stopped after %.2f s drain", time.monotonic() - t0)
