"""ServiceConfig: flags > env SREFINER_* > defaults, validated once."""

from __future__ import annotations

from pathlib import Path

import pytest

from service.config import REPO_ROOT, load_config


def test_precedence_flags_env_defaults():
    env = {"SREFINER_PORT": "6000", "SREFINER_MODEL_DIR": "/models", "SREFINER_MAX_QUEUE_DELAY_MS": "0.5"}
    cfg = load_config({"port": 7000, "host": None}, env)
    assert cfg.port == 7000 and cfg.host == "127.0.0.1"
    assert cfg.model_dir == Path("/models") and cfg.max_queue_delay_ms == 0.5
    assert load_config({}, {}).model_dir == REPO_ROOT / "artifacts"


@pytest.mark.parametrize(
    "bad",
    [
        {"max_queue": 0},
        {"port": 70000},
        {"tls_cert": "/nonexistent.pem", "tls_key": "/nonexistent.key"},
        {"tls_cert": "/x.pem"},
        {"max_queue_delay_ms": -1},
        {"token_file": "/nonexistent.tokens"},
        {"tls_client_allow": "planner"},
        {"max_queue_wait_ms": 0},
        {"overload_queue_wait_ms": 900.0},
        {"max_concurrent_streams": 0},
        {"max_connection_age_s": -1},
        {"health_port": 70000},
        {"worker_nice": -1},
        {"worker_nice": 20},
    ],
    ids=[
        "queue",
        "port",
        "tls_missing",
        "tls_half",
        "delay",
        "token_missing",
        "allow_without_mtls",
        "wait",
        "overload_above_max",
        "streams",
        "age",
        "health_port",
        "nice_negative",
        "nice_above_19",
    ],
)
def test_invalid_values_fail_at_start(bad):
    with pytest.raises(ValueError, match="invalid service config"):
        load_config(bad, {})
