"""SIGTERM on a subprocess server: readiness flips, every admitted request is answered, clean exit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import grpc
from grpc_health.v1 import health_pb2, health_pb2_grpc
from svc_helpers import free_port, scrape, start_subprocess_server, stop_subprocess, synthetic_scene

from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc
from service.client import channel_options


def _admitted(metrics_port: int) -> float:
    """Refine requests the server has admitted so far: in flight + answered OK."""
    return scrape(metrics_port, "srefiner_inflight_requests") + scrape(
        metrics_port, r'srefiner_requests_total\{code="OK",method="Refine"\}'
    )


def _start(model_dir, metrics_port: int) -> tuple[subprocess.Popen, int]:  # noqa: ANN001
    # every request of the burst is admitted (shedding is tested in test_admission)
    return start_subprocess_server(
        model_dir, metrics_port, "--grace-s", "10", "--max-queue-wait-ms", "60000", "--overload-queue-wait-ms", "60000"
    )


def test_sigterm_drains_admitted_requests(model_dir):
    metrics_port = free_port()
    proc, port = _start(model_dir, metrics_port)
    try:
        ch = grpc.insecure_channel(f"127.0.0.1:{port}", channel_options())
        stub = pb_grpc.RefinerServiceStub(ch)
        health = health_pb2_grpc.HealthStub(ch)
        req = pb.RefineRequest(scenes=[synthetic_scene(f"s{i}", agents=32, seed=i) for i in range(4)])
        futures = [stub.Refine.future(req, timeout=20) for _ in range(40)]
        deadline = time.monotonic() + 15
        while _admitted(metrics_port) < len(futures) and time.monotonic() < deadline:
            time.sleep(0.005)  # SIGTERM only once every request is admitted (in flight or answered)
        # >=: a request finishing between the two gauge reads may be counted in both (in flight, then OK)
        assert _admitted(metrics_port) >= len(futures)
        proc.send_signal(signal.SIGTERM)
        # readiness flips when the server's event loop handles the signal: on a loaded 2-core host that loop may
        # be busy answering for a while, so poll (2 s at most) instead of assuming it happens within 0.1 s
        flip_by, not_serving = time.monotonic() + 2.0, health_pb2.HealthCheckResponse.NOT_SERVING
        check = health_pb2.HealthCheckRequest(service="")
        while (status := health.Check(check, timeout=5).status) != not_serving and time.monotonic() < flip_by:
            time.sleep(0.01)
        assert status == not_serving
        # every request was admitted before SIGTERM, so every one is answered
        answers = [f.result() for f in futures]
        assert all(r.results[i].status.code == 0 for r in answers for i in range(4))
        assert proc.wait(timeout=15) == 0
        out = proc.stdout.read()
        assert "stopped" in out
        ch.close()
    finally:
        stop_subprocess(proc)


CLIENTS = Path(__file__).with_name("drain_clients.py")


def _drain_codes(model_dir) -> tuple[list[str], int]:  # noqa: ANN001
    """Start a server, run the client process across its SIGTERM: (every call's code, the client's exit code)."""
    metrics_port = free_port()
    proc, port = _start(model_dir, metrics_port)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(CLIENTS.parent), str(CLIENTS.parents[1])]))
    try:
        clients = subprocess.Popen(
            [sys.executable, str(CLIENTS), str(port), "3.5", "4"], stdout=subprocess.PIPE, text=True, env=env
        )
        try:
            assert clients.stdout is not None and clients.stdout.readline().strip() == "started"
            time.sleep(1.0)
            proc.send_signal(signal.SIGTERM)
            out, _ = clients.communicate(timeout=30)
        finally:
            clients.kill()
        assert proc.wait(timeout=15) == 0
    finally:
        stop_subprocess(proc)
    return (json.loads(out) if clients.returncode == 0 else []), clients.returncode


def test_requests_during_the_drain_get_unavailable_never_cancelled(model_dir):
    """A steady stream of calls across SIGTERM from clients with the shipped channel config (client-side health
    checking): each call is answered OK (admitted before the drain) or UNAVAILABLE (the client saw readiness go
    NOT_SERVING, or the server refused it); none is CANCELLED, which retry policies would not retry.
    The clients run in a child process: if grpcio's client crashes there (killed by a signal: a client-library
    fault, not the server's), the run is repeated once with a fresh server; a second crash fails."""
    codes, rc = _drain_codes(model_dir)
    if rc < 0:
        warnings.warn(f"the client process died of signal {-rc}; repeating once", stacklevel=1)
        codes, rc = _drain_codes(model_dir)
    assert rc == 0, f"client process exit code {rc}"
    assert set(codes) <= {"OK", "UNAVAILABLE"}, sorted(set(codes))
    assert codes.count("OK") > 10 and codes.count("UNAVAILABLE") > 10
