"""SIGTERM on a subprocess server: readiness flips, every admitted request is answered, clean exit."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import grpc
from grpc_health.v1 import health_pb2, health_pb2_grpc
from svc_helpers import synthetic_scene

from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc
from service.client import channel_options


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _admitted(metrics_port: int) -> float:
    """Refine requests the server has admitted so far: in flight + answered OK."""
    text = urllib.request.urlopen(f"http://127.0.0.1:{metrics_port}/metrics", timeout=5).read().decode()
    inflight = re.search(r"^srefiner_inflight_requests (\S+)$", text, re.M)
    ok = re.search(r'^srefiner_requests_total\{code="OK",method="Refine"\} (\S+)$', text, re.M)
    return (float(inflight.group(1)) if inflight else 0.0) + (float(ok.group(1)) if ok else 0.0)


def _start(model_dir, metrics_port: int) -> tuple[subprocess.Popen, int]:  # noqa: ANN001
    env = {**os.environ, "OMP_NUM_THREADS": "1", "SREFINER_DRAIN_DELAY_S": "1.0"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "service",
            "--port",
            "0",
            "--metrics-port",
            str(metrics_port),
            "--model-dir",
            str(model_dir),
            "--grace-s",
            "10",
            "--max-queue-wait-ms",
            "60000",  # every request of the burst is admitted (shedding is tested in test_admission)
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 30
    port = None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if m := re.search(r"listening on 127\.0\.0\.1:(\d+)", line):
            port = int(m.group(1))
        if "ready" in line and port:
            return proc, port
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError("server did not become ready")


def test_sigterm_drains_admitted_requests(model_dir):
    metrics_port = _free_port()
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
        assert _admitted(metrics_port) == len(futures)
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.1)
        status = health.Check(health_pb2.HealthCheckRequest(service=""), timeout=5).status
        assert status == health_pb2.HealthCheckResponse.NOT_SERVING
        # every request was admitted before SIGTERM, so every one is answered
        answers = [f.result() for f in futures]
        assert all(r.results[i].status.code == 0 for r in answers for i in range(4))
        assert proc.wait(timeout=15) == 0
        out = proc.stdout.read()
        assert "stopped" in out
        ch.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_requests_during_the_drain_get_unavailable_never_cancelled(model_dir):
    """A steady stream of calls across SIGTERM from clients with the shipped channel config (client-side health
    checking): each call is answered OK (admitted before the drain) or UNAVAILABLE (the client saw readiness go
    NOT_SERVING, or the server refused it); none is CANCELLED, which retry policies would not retry."""
    from concurrent.futures import ThreadPoolExecutor

    metrics_port = _free_port()
    proc, port = _start(model_dir, metrics_port)
    codes: list[str] = []
    req = pb.RefineRequest(scenes=[synthetic_scene("d", agents=8)])

    def client(stop_at: float) -> None:
        with grpc.insecure_channel(f"127.0.0.1:{port}", channel_options(balanced=True)) as ch:
            stub = pb_grpc.RefinerServiceStub(ch)
            while time.monotonic() < stop_at:
                try:
                    stub.Refine(req, timeout=5)
                    codes.append("OK")
                except grpc.RpcError as e:
                    codes.append(e.code().name)
                    time.sleep(0.01)

    try:
        stop_at = time.monotonic() + 3.5
        with ThreadPoolExecutor(4) as pool:
            jobs = [pool.submit(client, stop_at) for _ in range(4)]
            time.sleep(1.0)
            proc.send_signal(signal.SIGTERM)
            for j in jobs:
                j.result()
        assert proc.wait(timeout=15) == 0
        assert set(codes) <= {"OK", "UNAVAILABLE"}, sorted(set(codes))
        assert codes.count("OK") > 10 and codes.count("UNAVAILABLE") > 10
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
