"""ServiceConfig: frozen, built once at start from flags, then env `SREFINER_*`, then defaults; validated."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from model import io_spec

REPO_ROOT = Path(__file__).resolve().parents[1]
ENV_PREFIX = "SREFINER_"
MAX_NICE = 19  # the lowest priority Linux gives a thread


@dataclass(frozen=True)
class ServiceConfig:
    """Every serving knob. Env names are `SREFINER_<FIELD>` upper-cased, e.g. SREFINER_MODEL_DIR.

    metrics_port: 0 picks a free port (tests), negative disables the metrics endpoint.
    max_message_bytes: gRPC max receive AND send size. 32 MiB holds the worst legal request
        (64 scenes x 128 agents x K*T*2 floats plus 1024 lanes per scene) with margin; anything larger
        is refused by the library with RESOURCE_EXHAUSTED before it reaches our code.
    drain_delay_s: on SIGTERM, time between readiness NOT_SERVING and refusing new work (lets probes
        and load balancers see NOT_SERVING first).
    max_queue_wait_ms: a request is shed (RESOURCE_EXHAUSTED) when the work already queued or running is
        estimated to take longer than this (a burst on a server with spare capacity queues up to this).
    max_queue_delay_ms: while every worker already has a batch, a new batch waits at most this long for more
        requests to share it (it could not start sooner); on an idle server a lone request runs at once.
    max_batch_padding: scenes share a batch only while padding them to the widest adds at most this fraction
        of their real agent slots (0 = only scenes of equal agent count share a batch).
    overload_queue_wait_ms: the same limit under sustained overload (work offered in the last 0.25 s needs
        at least 1.5x what the workers and the usable cores can do, until below 1x; `service.cost.Demand`);
        keeps admitted latency low when offered load exceeds capacity. <= max_queue_wait_ms.
    metrics_host: bind address of /metrics (empty = `host`), e.g. 127.0.0.1 for a local scraper only.
    token_file: bearer tokens, one per line (`#` comments); set, every RPC but health needs
        `authorization: Bearer <token>` (e.g. a Kubernetes Secret mounted as a file).
    tls_client_allow: with mTLS, comma-separated client identities (certificate common name or a DNS/URI
        subject alternative name) allowed to call; empty = any certificate signed by tls_client_ca.
    health_port: a second, plaintext listener with grpc.health.v1 only (kubelet's native gRPC probes cannot
        speak TLS or send tokens); negative = none, 0 = any free port.
    reflection: gRPC server reflection (grpcurl without the proto); off unless asked for.
    reuse_port: let several server processes bind the same port (SO_REUSEPORT; the kernel spreads connections),
        one process per core; off by default so that a second server on a taken port fails loudly.
    max_concurrent_streams: RPCs in flight per HTTP/2 connection.
    lane_cache: decoded lanes of this many distinct lane lists are kept (LRU, keyed by the lanes' bytes:
        `service.lane_cache`), so a client resending the same map region skips their validation and
        resampling; 0 = off. An entry holds at most MAX_LANES pieces x (2 LANE_POINTS + LANE_ATTR_DIM) float32
        (106 KB), so the default 256 entries stay under 28 MB.
    max_connection_age_s / max_connection_age_grace_s: connections are closed (GOAWAY) after this age, with
        this grace for their RPCs, so clients re-resolve and spread over replicas; 0 = no limit.
    worker_nice: the inference threads run this much nicer than the process (its nice value + this, at most 19;
        Linux), so that the event loop, which accepts, decodes and answers every request, is not left waiting
        for a core behind them; 0 = the same priority. On a machine shared with other busy processes this also
        lowers the inference threads' share against those (docs/latency_history.md, session 21). Model
        loading and warm-up run on these threads too, and onnxruntime's intra-op threads inherit their value.
    """

    host: str = "127.0.0.1"
    port: int = 50051
    metrics_port: int = 9464
    model_dir: Path = REPO_ROOT / "artifacts"
    intra_op_threads: int = 1
    inter_op_threads: int = 1
    inference_workers: int = 2  # fastest measured on the 2-core reference machine (README "Latency")
    max_batch_scenes: int = 4  # p99 lower than with 32 at the same throughput (docs/latency_history.md, session 19)
    max_batch_agents: int = 256
    max_batch_padding: float = 0.1
    max_queue_delay_ms: float = 2.0
    max_queue: int = 256
    max_queue_wait_ms: float = 800.0
    overload_queue_wait_ms: float = 20.0  # 2x overload on one core: admitted p99 <= 3x unloaded (README)
    grace_s: float = 10.0
    drain_delay_s: float = 0.0
    max_message_bytes: int = io_spec.MAX_MESSAGE_BYTES
    warmup: bool = True
    tls_cert: Path | None = None
    tls_key: Path | None = None
    tls_client_ca: Path | None = None
    tls_client_allow: str = ""
    token_file: Path | None = None
    metrics_host: str = ""
    health_port: int = -1
    reflection: bool = False
    reuse_port: bool = False
    max_concurrent_streams: int = 64
    lane_cache: int = 256
    max_connection_age_s: float = 300.0
    max_connection_age_grace_s: float = 30.0
    worker_nice: int = 10  # 2-core machine: histogram / client 0.85-0.86, 0.76-0.78 at 0 (docs/latency_history.md)

    def __post_init__(self) -> None:
        _check(0 <= self.port <= 65535, "port must be in 0..65535")
        _check(self.metrics_port <= 65535, "metrics_port must be <= 65535")
        _check(self.health_port <= 65535, "health_port must be <= 65535")
        for name in (
            "intra_op_threads",
            "inter_op_threads",
            "inference_workers",
            "max_batch_scenes",
            "max_batch_agents",
            "max_queue",
            "max_message_bytes",
            "max_concurrent_streams",
        ):
            _check(getattr(self, name) >= 1, f"{name} must be >= 1")
        _check(self.max_queue_delay_ms >= 0, "max_queue_delay_ms must be >= 0")
        _check(self.max_batch_padding >= 0, "max_batch_padding must be >= 0")
        _check(self.lane_cache >= 0, "lane_cache must be >= 0 (0 = off)")
        _check(0 <= self.worker_nice <= MAX_NICE, f"worker_nice must be in 0..{MAX_NICE} (0 = the same priority)")
        _check(
            0 < self.overload_queue_wait_ms <= self.max_queue_wait_ms,
            "need 0 < overload_queue_wait_ms <= max_queue_wait_ms",
        )
        _check(self.grace_s >= 0 and self.drain_delay_s >= 0, "grace_s and drain_delay_s must be >= 0")
        _check((self.tls_cert is None) == (self.tls_key is None), "tls_cert and tls_key go together")
        _check(self.tls_client_ca is None or self.tls_cert is not None, "tls_client_ca needs tls_cert/tls_key")
        _check(
            self.max_connection_age_s >= 0 and self.max_connection_age_grace_s >= 0,
            "max_connection_age_s and max_connection_age_grace_s must be >= 0",
        )
        _check(not self.tls_client_allow or self.tls_client_ca is not None, "tls_client_allow needs tls_client_ca")
        for p in (self.tls_cert, self.tls_key, self.tls_client_ca, self.token_file):
            _check(p is None or Path(p).is_file(), f"file not found: {p}")

    @property
    def tls(self) -> bool:
        return self.tls_cert is not None

    @property
    def client_allow(self) -> frozenset[str]:
        return frozenset(x.strip() for x in self.tls_client_allow.split(",") if x.strip())


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(f"invalid service config: {message}")


def _coerce(kind: Any, raw: Any) -> Any:
    text = str(raw)
    if kind in (bool, "bool"):
        return text.lower() in ("1", "true", "yes", "on")
    if kind in (int, "int"):
        return int(text)
    if kind in (float, "float"):
        return float(text)
    if kind in (str, "str"):
        return text
    return Path(text)  # Path and Path | None


def load_config(overrides: Mapping[str, Any] | None = None, env: Mapping[str, str] | None = None) -> ServiceConfig:
    """Flags (non-None `overrides`) win over env `SREFINER_*`, which wins over the defaults."""
    env = os.environ if env is None else env
    overrides = overrides or {}
    values: dict[str, Any] = {}
    for f in fields(ServiceConfig):
        if overrides.get(f.name) is not None:
            values[f.name] = _coerce(f.type, overrides[f.name])
        elif (raw := env.get(ENV_PREFIX + f.name.upper())) not in (None, ""):
            values[f.name] = _coerce(f.type, raw)
    return ServiceConfig(**values)
