"""deploy/Dockerfile: hadolint, the structure the brief requires, and the shipped health probe."""

from __future__ import annotations

import json
import re
import sys
from concurrent import futures

import grpc
import pytest
from grpc_health.v1 import health, health_pb2, health_pb2_grpc

from tests.deploy.conftest import DEPLOY, REPO, run

DOCKERFILE = DEPLOY / "Dockerfile"


def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) with line continuations joined and comments dropped."""
    text = re.sub(r"\\\n\s*", " ", DOCKERFILE.read_text())
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return [(ln.split(None, 1)[0].upper(), ln.split(None, 1)[1]) for ln in lines]


def test_hadolint_clean(tool) -> None:  # noqa: ANN001
    proc = run([tool("hadolint"), str(DOCKERFILE)])
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_structure() -> None:
    ins = instructions()
    assert ins[0] == ("ARG", "BASE_IMAGE=python:3.11-slim")
    froms = [a for i, a in ins if i == "FROM"]
    assert len(froms) == 2 and all(f.startswith("${BASE_IMAGE}") for f in froms)
    runtime = ins[[i for i, _ in ins].index("FROM", 2) :]  # the last stage
    user = [a for i, a in runtime if i == "USER"]
    assert user == ["10001:10001"]
    entry = json.loads(dict(runtime)["ENTRYPOINT"])  # exec form: python is PID 1 and gets SIGTERM
    assert entry == ["/opt/venv/bin/srefiner", "serve"]
    assert "srefiner-health" in dict(runtime)["HEALTHCHECK"]
    env = dict(runtime)["ENV"]
    assert "PYTHONDONTWRITEBYTECODE=1" in env and "SREFINER_MODEL_DIR=/opt/srefiner/models" in env
    assert not any(i == "RUN" and "pip" in a for i, a in runtime)  # nothing installed at the last stage
    installs = " ".join(a for i, a in ins if i == "RUN")
    assert "/wheels/requirements.txt" in installs  # srefiner[serve]==<version>, written by scripts/image.sh
    assert "torch" not in installs.replace("find_spec('torch') is not None", "")  # the build fails on torch


def test_dockerignore_sends_only_staged_files() -> None:
    lines = [ln for ln in (REPO / ".dockerignore").read_text().splitlines() if ln and not ln.startswith("#")]
    assert lines[0] == "**"
    assert sorted(lines[1:]) == ["!build/models", "!build/wheelhouse", "!deploy/grpc_health_probe.py"]


@pytest.fixture
def health_server():
    server = grpc.server(futures.ThreadPoolExecutor(2))
    servicer = health.HealthServicer()
    health_pb2_grpc.add_HealthServicer_to_server(servicer, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    yield servicer, f"127.0.0.1:{port}"
    server.stop(0)


def probe(addr: str, service: str) -> int:
    cmd = [sys.executable, str(DEPLOY / "grpc_health_probe.py"), "--addr", addr, "--service", service, "--timeout", "2"]
    return run(cmd, timeout=20).returncode


def test_health_probe_exit_codes(health_server) -> None:  # noqa: ANN001
    servicer, addr = health_server
    servicer.set("srefiner.v1.RefinerService", health_pb2.HealthCheckResponse.NOT_SERVING)
    assert probe(addr, "srefiner.v1.RefinerService") == 1
    servicer.set("srefiner.v1.RefinerService", health_pb2.HealthCheckResponse.SERVING)
    assert probe(addr, "srefiner.v1.RefinerService") == 0
    assert probe(addr, "no.such.Service") == 1  # NOT_FOUND
