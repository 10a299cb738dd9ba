"""Service test helpers: server on 127.0.0.1:0 on its own loop thread, `srefiner serve` subprocesses, metrics,
synthetic scenes."""

from __future__ import annotations

import asyncio
import os
import re
import subprocess
import sys
import threading
import time
import urllib.request

import grpc
import numpy as np
from helpers import free_port  # noqa: F401 - re-exported for the service tests
from prometheus_client import REGISTRY

from model import io_spec
from service._proto import refiner_pb2_grpc as pb_grpc
from service.client import channel_options, scene_to_proto
from service.config import ServiceConfig
from service.server import RefinerServer

K, T = io_spec.NUM_MODES, io_spec.FUT_STEPS


def start_subprocess_server(model_dir, metrics_port: int, *flags: str, drain_delay_s: float = 1.0):  # noqa: ANN001, ANN201
    """`python -m service` on 127.0.0.1 (gRPC port 0) with these extra flags; returns (Popen, gRPC port) once
    it logs "ready". The caller stops it (SIGTERM, then kill in a finally)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "SREFINER_DRAIN_DELAY_S": str(drain_delay_s)}
    cmd = [
        sys.executable,
        "-m",
        "service",
        "--port",
        "0",
        "--metrics-port",
        str(metrics_port),
        "--model-dir",
        str(model_dir),
        *flags,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    deadline = time.monotonic() + 30
    port = None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        if m := re.search(r"listening on 127\.0\.0\.1:(\d+)", line):
            port = int(m.group(1))
        if "ready" in line and port:
            return proc, port
        if not line and proc.poll() is not None:
            break
    stop_subprocess(proc)
    raise AssertionError("server did not become ready")


def stop_subprocess(proc: subprocess.Popen) -> None:
    """Kill it if it still runs, reap it and close its output pipe (every test's finally)."""
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()


def scrape(metrics_port: int, pattern: str) -> float:
    """The value of the first /metrics line matching `pattern` (a regex for the name and labels), 0 if none."""
    text = urllib.request.urlopen(f"http://127.0.0.1:{metrics_port}/metrics", timeout=5).read().decode()
    m = re.search(rf"^{pattern} (\S+)$", text, re.M)
    return float(m.group(1)) if m else 0.0


class Gate:
    """Holds every batch of one model on the executor until `open()`; `entered` is set once one is held."""

    def __init__(self) -> None:
        self.entered = threading.Event()
        self._open = threading.Event()

    def open(self) -> None:
        self._open.set()

    def wait(self) -> None:
        self.entered.set()
        if not self._open.wait(30):
            raise TimeoutError("the test never opened the gate")


class ServerThread:
    """A RefinerServer running on a private event loop thread; `call` runs a coroutine there."""

    def __init__(self, cfg: ServiceConfig) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.server = self.call(self._make(cfg))
        self.port = self.call(self.server.start())
        self.channel = grpc.insecure_channel(f"127.0.0.1:{self.port}", channel_options())
        self.stub = pb_grpc.RefinerServiceStub(self.channel)
        self.gates: list[Gate] = []

    @staticmethod
    async def _make(cfg: ServiceConfig) -> RefinerServer:
        return RefinerServer(cfg)

    def call(self, coro, timeout: float = 30.0):  # noqa: ANN001
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def wait_ready(self) -> None:
        self.call(self.server.wait_ready())

    def slow_down(self, model: str, seconds: float, per_slot_s: float = 0.0) -> None:
        """Make every `model` batch take at least `seconds` + `per_slot_s` x padded agent slots (wraps
        OnnxModel.run on the executor thread)."""
        onnx_model = getattr(self.server.state.engine, model)
        run = onnx_model.run

        def slow(feeds):  # noqa: ANN001
            threading.Event().wait(seconds + per_slot_s * feeds["agent_mask"].size)
            return run(feeds)

        onnx_model.run = slow

    def hold(self, model: str) -> Gate:
        """Every `model` batch waits on the returned gate before it runs (events, not timing, order a test)."""
        gate = Gate()
        onnx_model = getattr(self.server.state.engine, model)
        run = onnx_model.run

        def held(feeds):  # noqa: ANN001
            gate.wait()
            return run(feeds)

        onnx_model.run = held
        self.gates.append(gate)
        return gate

    def close(self) -> None:
        for gate in self.gates:  # a failed test must not leave a batch held
            gate.open()
        self.channel.close()
        self.call(self.server.stop())
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)
        if not self.thread.is_alive():
            self.loop.close()


def metric(name: str, **labels: str) -> float:
    return REGISTRY.get_sample_value(name, labels) or 0.0


def synthetic_scene(scene_id: str = "s", agents: int = 4, lanes: int = 3, seed: int = 0, x0: float = 0.0):
    """A plausible refine scene: agents driving along +x, K modes fanning out, straight lanes."""
    rng = np.random.default_rng(seed)
    pose = np.zeros((agents, 3), np.float32)
    pose[:, 0] = x0 + rng.uniform(-20, 20, agents)
    pose[:, 1] = rng.uniform(-20, 20, agents)
    steps = np.arange(1, T + 1, dtype=np.float32)
    modes = np.zeros((agents, K, T, 2), np.float32)
    modes[..., 0] = pose[:, None, None, 0] + steps * 1.0
    modes[..., 1] = pose[:, None, None, 1] + np.linspace(-0.05, 0.05, K)[None, :, None] * steps
    hist = pose[:, None, :2] - np.arange(io_spec.HIST_STEPS - 1, -1, -1, dtype=np.float32)[None, :, None] * [
        1,
        0,
    ]
    lane_pts = np.array(
        [np.stack([np.linspace(-30, 30, 7), np.full(7, 3.5 * j)], -1) for j in range(lanes)], np.float32
    ).reshape(lanes, 7, 2)
    return scene_to_proto(scene_id, np.arange(agents), pose, modes, hist.astype(np.float32), None, lane_pts)
