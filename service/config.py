"""ServiceConfig: frozen, built once at start from flags, then env `SREFINER_*`, then defaults; validated."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
ENV_PREFIX = "SREFINER_"


@dataclass(frozen=True)
class ServiceConfig:
    """Every serving knob. Env names are `SREFINER_<FIELD>` upper-cased, e.g. SREFINER_MODEL_DIR.

    metrics_port: 0 picks a free port (tests), negative disables the metrics endpoint.
    max_message_bytes: gRPC max receive AND send size. 32 MiB holds the worst legal request
        (64 scenes x 128 agents x K*T*2 floats plus 1024 lanes per scene) with margin; anything larger
        is refused by the library with RESOURCE_EXHAUSTED before it reaches our code.
    drain_delay_s: on SIGTERM, time between readiness NOT_SERVING and refusing new work (lets probes
        and load balancers see NOT_SERVING first).
    """

    host: str = "127.0.0.1"
    port: int = 50051
    metrics_port: int = 9464
    model_dir: Path = REPO_ROOT / "artifacts"
    intra_op_threads: int = 1
    inter_op_threads: int = 1
    inference_workers: int = 1
    max_batch_scenes: int = 32
    max_batch_agents: int = 1024
    max_queue_delay_ms: float = 2.0
    max_queue: int = 256
    grace_s: float = 10.0
    drain_delay_s: float = 0.0
    max_message_bytes: int = 32 * 1024 * 1024
    warmup: bool = True
    tls_cert: Path | None = None
    tls_key: Path | None = None
    tls_client_ca: Path | None = None

    def __post_init__(self) -> None:
        _check(0 <= self.port <= 65535, "port must be in 0..65535")
        _check(self.metrics_port <= 65535, "metrics_port must be <= 65535")
        for name in (
            "intra_op_threads",
            "inter_op_threads",
            "inference_workers",
            "max_batch_scenes",
            "max_batch_agents",
            "max_queue",
            "max_message_bytes",
        ):
            _check(getattr(self, name) >= 1, f"{name} must be >= 1")
        _check(self.max_queue_delay_ms >= 0, "max_queue_delay_ms must be >= 0")
        _check(self.grace_s >= 0 and self.drain_delay_s >= 0, "grace_s and drain_delay_s must be >= 0")
        _check((self.tls_cert is None) == (self.tls_key is None), "tls_cert and tls_key go together")
        _check(
            self.tls_client_ca is None or self.tls_cert is not None, "tls_client_ca needs tls_cert/tls_key"
        )
        for p in (self.tls_cert, self.tls_key, self.tls_client_ca):
            _check(p is None or Path(p).is_file(), f"TLS file not found: {p}")

    @property
    def tls(self) -> bool:
        return self.tls_cert is not None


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


def load_config(
    overrides: Mapping[str, Any] | None = None, env: Mapping[str, str] | None = None
) -> ServiceConfig:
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
