"""Integration: a real Prometheus on 127.0.0.1 scrapes a real `python -m service` subprocess during a short
real-scene Refine load, evaluates deploy/prometheus/rules, and answers per-scene latency queries over its
HTTP API. Models: artifacts/ when both ONNX files are there, else the service tests' fixture models."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from helpers import free_port

from service.metrics import agent_bucket
from tests.deploy.conftest import DEPLOY, REPO

pytestmark = pytest.mark.integration

LISTEN = re.compile(r"listening on 127\.0\.0\.1:(\d+) metrics=(\d+)")


def _import(path: Path, name: str):  # noqa: ANN202
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


smoke = _import(DEPLOY / "smoke_client.py", "srefiner_smoke_client")


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory) -> Path:
    art = REPO / "artifacts"
    if all((art / f"{n}.{e}").is_file() for n in ("refiner", "baseline") for e in ("onnx", "json")):
        return art
    fixtures = _import(REPO / "tests" / "service" / "fixture_models.py", "srefiner_fixture_models")
    return fixtures.export_fixtures(tmp_path_factory.mktemp("it_models"))


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


@pytest.fixture(scope="module")
def service(model_dir: Path, tmp_path_factory) -> Iterator[tuple[int, int]]:
    """(grpc port, metrics port) of a server subprocess on 127.0.0.1."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    log = tmp_path_factory.mktemp("it_service") / "serve.log"
    cmd = [
        sys.executable,
        "-m",
        "service",
        "--host",
        "127.0.0.1",
        "--port",
        "0",
        "--metrics-port",
        "0",
        "--model-dir",
        str(model_dir),
        "--grace-s",
        "5",
    ]
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30
        while not (match := LISTEN.search(log.read_text())):
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        yield int(match[1]), int(match[2])
    finally:
        stop(proc)
    assert proc.returncode == 0, log.read_text()  # SIGTERM drains and exits cleanly


@pytest.fixture(scope="module")
def prometheus(tool, service: tuple[int, int], tmp_path_factory) -> Iterator[str]:  # noqa: ANN001
    """Base URL of a Prometheus scraping the service every second, with the project's rules loaded."""
    tmp = tmp_path_factory.mktemp("it_prometheus")
    config = {
        "global": {"scrape_interval": "1s", "evaluation_interval": "1s"},
        "rule_files": [str(p) for p in sorted((DEPLOY / "prometheus" / "rules").glob("*.yml"))],
        "scrape_configs": [{"job_name": "srefiner", "static_configs": [{"targets": [f"127.0.0.1:{service[1]}"]}]}],
    }
    (tmp / "prometheus.yml").write_text(yaml.safe_dump(config))
    port = free_port()
    cmd = [
        tool("prometheus"),
        f"--config.file={tmp / 'prometheus.yml'}",
        f"--storage.tsdb.path={tmp / 'data'}",
        f"--web.listen-address=127.0.0.1:{port}",
        "--log.level=warn",
    ]
    with open(tmp / "prometheus.log", "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:
            assert proc.poll() is None, (tmp / "prometheus.log").read_text()
            try:
                with urllib.request.urlopen(f"{url}/-/ready", timeout=1) as r:  # noqa: S310
                    if r.status == 200:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "prometheus not ready in 30 s"
            time.sleep(0.2)
        yield url
    finally:
        stop(proc)


def query(url: str, promql: str) -> list[dict]:
    q = urllib.parse.urlencode({"query": promql})
    with urllib.request.urlopen(f"{url}/api/v1/query?{q}", timeout=5) as r:  # noqa: S310
        body = json.load(r)
    assert body["status"] == "success", body
    return body["data"]["result"]


def poll(url: str, promql: str, ok, timeout_s: float = 20.0) -> list[dict]:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while True:
        result = query(url, promql)
        if ok(result) or time.monotonic() > deadline:
            return result
        time.sleep(0.5)


def by_agents(result: list[dict]) -> dict[str, float]:
    return {r["metric"]["agents"]: float(r["value"][1]) for r in result}


def test_prometheus_scrapes_per_scene_latency(service, prometheus: str) -> None:  # noqa: ANN001
    grpc_port, _ = service
    tracks = smoke.load_tracks(smoke.data_root())
    frames = smoke.busiest_frames(tracks, 4)
    # Scenes of 1-8 and 9-16 real agents (the busiest frames hold 10-12 fully observed agents).
    scenes = [smoke.real_scene(tracks, f, max_agents=cap) for f in frames for cap in (6, 16)]
    request = smoke.pb.RefineRequest(scenes=scenes)
    expected = Counter(agent_bucket(len(s.agents)) for s in scenes)
    assert set(expected) == {"1-8", "9-16"}
    up = 'up{job="srefiner"}'
    assert poll(prometheus, up, lambda r: r and r[0]["value"][1] == "1"), "target never scraped"
    requests = 0
    with smoke.RefinerClient(f"127.0.0.1:{grpc_port}", timeout_s=10.0) as client:
        smoke.wait_ready(client.channel, 30)
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end and requests < 200:  # bounded in time and count
            smoke.check_refine(client.refine(request.scenes), request)
            requests += 1
    want = {b: float(n * requests) for b, n in expected.items()}

    count = 'sum by (agents) (srefiner_scene_latency_seconds_count{job="srefiner",method="Refine"})'
    assert by_agents(poll(prometheus, count, lambda r: by_agents(r) == want)) == want

    p99 = (
        "histogram_quantile(0.99, sum by (le, agents) "
        '(rate(srefiner_scene_latency_seconds_bucket{method="Refine"}[30s])))'
    )
    rule = 'srefiner:scene_latency_seconds:p99_by_agents{method="Refine"}'
    for promql in (p99, rule):  # raw histogram, then the recording rule evaluated by this Prometheus
        q99 = by_agents(poll(prometheus, promql, lambda r: set(by_agents(r)) == set(want)))
        assert set(q99) == set(want) and all(0.0 < v < 2.5 for v in q99.values()), (promql, q99)
    ok = float(query(prometheus, 'sum(srefiner_requests_total{method="Refine",code="OK"})')[0]["value"][1])
    assert ok == requests
