"""The C++ client (clients/cpp, built by `make cpp`, part of `make test`) against the Python server with the
shipped models: real INTERACTION scenes refined bit-for-bit as through service/client.py, identical per-scene
statuses for a batch mixing good and malformed scenes, DEADLINE_EXCEEDED for an impossible deadline, health,
bearer tokens, mTLS with an allow-list, and the same channel service config as the Python client."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from helpers import ARTIFACTS

from service._proto import refiner_pb2 as pb
from service.client import SERVICE_CONFIG
from tools.client_cli import baseline_modes, to_protos

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
CPP = ROOT / "build" / "cpp" / "srefiner_refine"


def _cpp(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    if not CPP.exists():
        raise AssertionError(f"{CPP} is missing: `make cpp` (run by `make test`) builds it")
    return subprocess.run([str(CPP), *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def real_request(real_scenes) -> pb.RefineRequest:
    scenes = real_scenes[:4]
    modes, _ = baseline_modes(scenes, str(ARTIFACTS))
    return pb.RefineRequest(scenes=to_protos(scenes, modes))


def _refined(res: pb.RefineResponse) -> list[bytes]:
    return [np.asarray(a.refined_xy, np.float32).tobytes() for r in res.results for a in r.agents]


def _statuses(res: pb.RefineResponse) -> list[tuple]:
    return [
        (r.scene_id, r.status.code, r.status.message, [(v.field, v.description) for v in r.status.violations])
        for r in res.results
    ]


def _refine_both(srv, request: pb.RefineRequest, tmp_path: Path) -> tuple[pb.RefineResponse, pb.RefineResponse]:  # noqa: ANN001
    (tmp_path / "req.pb").write_bytes(request.SerializeToString())
    out = tmp_path / "res.pb"
    run = _cpp(
        "--target",
        f"127.0.0.1:{srv.port}",
        "--in",
        str(tmp_path / "req.pb"),
        "--out",
        str(out),
        "--deadline-ms",
        "20000",
        "--quiet",
    )
    assert run.returncode == 0, run.stdout + run.stderr
    return pb.RefineResponse.FromString(out.read_bytes()), srv.stub.Refine(request, timeout=20)


def test_real_scenes_are_refined_bit_for_bit_as_through_the_python_client(make_server, real_request, tmp_path):
    srv = make_server(model_dir=ARTIFACTS)
    cpp, py = _refine_both(srv, real_request, tmp_path)
    assert all(r.status.code == 0 for r in cpp.results) and len(cpp.results) == len(real_request.scenes)
    assert _refined(cpp) == _refined(py) and len(_refined(cpp)) == sum(len(s.agents) for s in real_request.scenes)
    assert [a.id for r in cpp.results for a in r.agents] == [a.id for s in real_request.scenes for a in s.agents]
    assert cpp.refiner == py.refiner and cpp.refiner.sha256


def test_mixed_good_and_malformed_scenes_get_identical_statuses(make_server, real_request, tmp_path):
    srv = make_server(model_dir=ARTIFACTS)
    request = pb.RefineRequest()
    request.CopyFrom(real_request)
    bad_pose = request.scenes.add()
    bad_pose.CopyFrom(real_request.scenes[0])
    bad_pose.scene_id, bad_pose.agents[1].x = "bad-pose", float("nan")
    bad_modes = request.scenes.add()
    bad_modes.CopyFrom(real_request.scenes[1])
    bad_modes.scene_id = "bad-modes"
    del bad_modes.agents[0].modes_xy[5:]
    cpp, py = _refine_both(srv, request, tmp_path)
    assert _statuses(cpp) == _statuses(py)
    codes = [r.status.code for r in cpp.results]
    assert codes == [0] * len(real_request.scenes) + [3, 3]  # INVALID_ARGUMENT for the two broken ones only
    assert {v.field for v in cpp.results[-2].status.violations} == {"scenes[4].agents[1].x"}
    assert _refined(cpp) == _refined(py)


def test_impossible_deadline_health_and_service_config(make_server, real_request, tmp_path):
    srv = make_server(model_dir=ARTIFACTS)
    (tmp_path / "req.pb").write_bytes(real_request.SerializeToString())
    late = _cpp("--target", f"127.0.0.1:{srv.port}", "--in", str(tmp_path / "req.pb"), "--deadline-ms", "1")
    assert late.returncode == 1 and late.stdout.startswith("DEADLINE_EXCEEDED"), late.stdout + late.stderr
    health = _cpp("--target", f"127.0.0.1:{srv.port}", "--health")
    assert health.returncode == 0 and health.stdout.strip() == "SERVING", health.stdout + health.stderr
    ready = _cpp("--target", f"127.0.0.1:{srv.port}", "--health", "--service", "srefiner.v1.RefinerService")
    assert ready.stdout.strip() == "SERVING"
    config = _cpp("--print-service-config")
    assert json.loads(config.stdout) == json.loads(SERVICE_CONFIG)
    usage = _cpp("--target", f"127.0.0.1:{srv.port}")
    assert usage.returncode == 2 and "usage" in usage.stderr


def test_bearer_token_is_required_and_sent(make_server, real_request, tmp_path):
    tokens = tmp_path / "tokens"
    tokens.write_text("planner-secret\n")
    srv = make_server(model_dir=ARTIFACTS, token_file=tokens)
    (tmp_path / "req.pb").write_bytes(real_request.SerializeToString())
    target = ("--target", f"127.0.0.1:{srv.port}", "--in", str(tmp_path / "req.pb"), "--deadline-ms", "20000")
    denied = _cpp(*target)
    assert denied.returncode == 1 and denied.stdout.startswith("UNAUTHENTICATED"), denied.stdout
    allowed = _cpp(*target, "--token-file", str(tokens), "--quiet")
    assert allowed.returncode == 0, allowed.stdout + allowed.stderr


def test_mtls_with_a_client_certificate(make_server, real_request, pki, tmp_path):
    key, crt = pki["server"]
    srv = make_server(
        model_dir=ARTIFACTS, tls_cert=crt, tls_key=key, tls_client_ca=pki["ca"][1], tls_client_allow="planner.example"
    )
    (tmp_path / "req.pb").write_bytes(real_request.SerializeToString())
    base = (
        "--target",
        f"127.0.0.1:{srv.port}",
        "--in",
        str(tmp_path / "req.pb"),
        "--deadline-ms",
        "20000",
        "--tls-ca",
        str(pki["ca"][1]),
        "--quiet",
    )
    planner_key, planner_crt = pki["planner"]
    ok = _cpp(*base, "--tls-cert", str(planner_crt), "--tls-key", str(planner_key))
    assert ok.returncode == 0, ok.stdout + ok.stderr
    intruder_key, intruder_crt = pki["intruder"]
    denied = _cpp(*base, "--tls-cert", str(intruder_crt), "--tls-key", str(intruder_key))
    assert denied.returncode == 1 and denied.stdout.startswith("PERMISSION_DENIED"), denied.stdout
    no_cert = _cpp(*base)
    assert no_cert.returncode == 1 and no_cert.stdout.startswith("UNAVAILABLE"), no_cert.stdout
