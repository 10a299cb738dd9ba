"""Who may call: bearer tokens (accept/reject matrix, health open), mTLS (no cert / other CA / allow-list),
reflection off by default. Certificates come from the `pki` fixture (conftest.py, openssl CLI)."""

from __future__ import annotations

import grpc
import pytest
from grpc_health.v1 import health_pb2, health_pb2_grpc
from svc_helpers import metric, synthetic_scene

from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc
from service.auth import TokenCheck, read_tokens
from service.client import channel_options, credentials, token_metadata

REQ = pb.RefineRequest(scenes=[synthetic_scene("a", agents=2)])


def test_token_file_and_constant_time_check(tmp_path):
    f = tmp_path / "tokens"
    f.write_text("# planners\nalpha-123\n\n beta-456 \n")
    check = TokenCheck(read_tokens(f))
    assert check.accepts("Bearer alpha-123") and check.accepts("bearer beta-456")
    assert not any(check.accepts(v) for v in (None, "", "Bearer", "Bearer alpha", "Basic alpha-123", "alpha-123"))
    f.write_text("# nothing\n")
    with pytest.raises(ValueError, match="holds no token"):
        read_tokens(f)


def _code(fn) -> grpc.StatusCode:  # noqa: ANN001
    try:
        fn()
    except grpc.RpcError as e:
        return e.code()
    return grpc.StatusCode.OK


def test_tokens_gate_every_rpc_but_health(make_server, tmp_path):
    f = tmp_path / "tokens"
    f.write_text("s3cret-token\n")
    srv = make_server(token_file=f)
    stub, before = srv.stub, metric("srefiner_rejections_total", reason="unauthenticated")
    good, bad = token_metadata("s3cret-token"), token_metadata("guess")
    assert _code(lambda: stub.Refine(REQ, timeout=5, metadata=good)) == grpc.StatusCode.OK
    assert _code(lambda: stub.GetModelInfo(pb.GetModelInfoRequest(), timeout=5, metadata=good)) == grpc.StatusCode.OK
    for md in ((), bad, (("authorization", "s3cret-token"),)):
        assert _code(lambda md=md: stub.Refine(REQ, timeout=5, metadata=md)) == grpc.StatusCode.UNAUTHENTICATED
        assert _code(lambda md=md: stub.Predict(pb.PredictRequest(), timeout=5, metadata=md)) == (
            grpc.StatusCode.UNAUTHENTICATED
        )
        assert _code(lambda md=md: stub.GetModelInfo(pb.GetModelInfoRequest(), timeout=5, metadata=md)) == (
            grpc.StatusCode.UNAUTHENTICATED
        )
    health = health_pb2_grpc.HealthStub(srv.channel).Check(health_pb2.HealthCheckRequest(service=""), timeout=5)
    assert health.status == health_pb2.HealthCheckResponse.SERVING  # probes need no token
    assert metric("srefiner_rejections_total", reason="unauthenticated") == before + 9


def _tls_stub(port: int, pki, client: str | None) -> pb_grpc.RefinerServiceStub:  # noqa: ANN001
    key, crt = pki[client] if client else (None, None)
    creds = credentials(str(pki["ca"][1]), crt and str(crt), key and str(key))
    channel = grpc.secure_channel(f"127.0.0.1:{port}", creds, channel_options())
    return pb_grpc.RefinerServiceStub(channel)


def test_mtls_with_allow_list(make_server, pki):
    key, crt = pki["server"]
    srv = make_server(tls_cert=crt, tls_key=key, tls_client_ca=pki["ca"][1], tls_client_allow="planner.example")
    refine = lambda who: _code(lambda: _tls_stub(srv.port, pki, who).Refine(REQ, timeout=5))  # noqa: E731
    assert refine("planner") == grpc.StatusCode.OK
    assert refine("intruder") == grpc.StatusCode.PERMISSION_DENIED  # right CA, not on the list
    assert refine("foreign") == grpc.StatusCode.UNAVAILABLE  # other CA: the TLS handshake fails
    assert refine(None) == grpc.StatusCode.UNAVAILABLE  # no client certificate at all


def test_reflection_only_when_asked(make_server):
    from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc

    def services(srv) -> grpc.StatusCode:  # noqa: ANN001
        stub = reflection_pb2_grpc.ServerReflectionStub(srv.channel)
        req = reflection_pb2.ServerReflectionRequest(list_services="")
        return _code(lambda: list(stub.ServerReflectionInfo(iter([req]), timeout=5)))

    assert services(make_server()) == grpc.StatusCode.UNIMPLEMENTED
    assert services(make_server(reflection=True)) == grpc.StatusCode.OK


def test_health_port_serves_health_only_without_tls_or_token(make_server, pki, tmp_path):
    f = tmp_path / "tokens"
    f.write_text("t0k3n\n")
    key, crt = pki["server"]
    srv = make_server(tls_cert=crt, tls_key=key, token_file=f, health_port=0)
    with grpc.insecure_channel(f"127.0.0.1:{srv.server.health_port}") as ch:
        check = health_pb2_grpc.HealthStub(ch).Check(health_pb2.HealthCheckRequest(service=""), timeout=5)
        assert check.status == health_pb2.HealthCheckResponse.SERVING
        stub = pb_grpc.RefinerServiceStub(ch)
        assert _code(lambda: stub.Refine(REQ, timeout=5, metadata=token_metadata("t0k3n"))) == (
            grpc.StatusCode.UNIMPLEMENTED
        )
