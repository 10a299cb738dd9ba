"""Caller authentication: bearer tokens (an interceptor on every service but health) and an mTLS allow-list.

Tokens come from a file, one per line (`#` comments, blank lines ignored), read once at start; a Kubernetes
Secret mounted as a file works as is. A call is accepted when its `authorization` metadata is
`Bearer <token>` for one of them. The comparison is constant-time (SHA-256 digests compared with
`hmac.compare_digest` against every configured token, no early exit) and no token is ever logged.
Health checks (`grpc.health.v1.Health`) never need a token, so probes and load balancers work unchanged.

With mTLS (`tls_client_ca`) the TLS layer already refuses clients without a certificate from that CA; an
optional allow-list then names the identities (certificate common name or subject alternative name) that may
call RefinerService, checked per call from the auth context: others get PERMISSION_DENIED.
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import Awaitable, Callable, Iterable
from pathlib import Path
from typing import Any

import grpc

from service import metrics as m

HEALTH_PREFIX = "/grpc.health.v1.Health/"
IDENTITY_KEYS = ("x509_common_name", "x509_subject_alternative_name")


def read_tokens(path: str | Path) -> list[str]:
    """Tokens of a token file; raises ValueError when it holds none."""
    tokens = [ln.strip() for ln in Path(path).read_text().splitlines()]
    tokens = [t for t in tokens if t and not t.startswith("#")]
    if not tokens:
        raise ValueError(f"token file {path} holds no token")
    return tokens


def _digest(token: str) -> bytes:
    return hashlib.sha256(token.encode()).digest()


class TokenCheck:
    """Constant-time membership test of a presented bearer token."""

    def __init__(self, tokens: Iterable[str]) -> None:
        self._digests = [_digest(t) for t in tokens]

    def accepts(self, authorization: str | None) -> bool:
        scheme, _, token = (authorization or "").partition(" ")
        presented = _digest(token.strip())
        ok = False
        for d in self._digests:  # every token compared: timing does not tell which one matched
            ok |= hmac.compare_digest(presented, d)
        return ok and scheme.lower() == "bearer"


def _deny(code: grpc.StatusCode, message: str) -> grpc.RpcMethodHandler:
    async def abort(request: Any, context: grpc.aio.ServicerContext) -> None:
        await context.abort(code, message)

    return grpc.unary_unary_rpc_method_handler(abort)


class TokenInterceptor(grpc.aio.ServerInterceptor):  # type: ignore[misc]  # grpc ships no type stubs
    """UNAUTHENTICATED for every call but health without a valid bearer token (before the handler runs)."""

    def __init__(self, check: TokenCheck) -> None:
        self.check = check

    async def intercept_service(
        self,
        continuation: Callable[[grpc.HandlerCallDetails], Awaitable[grpc.RpcMethodHandler]],
        details: grpc.HandlerCallDetails,
    ) -> grpc.RpcMethodHandler:
        if details.method.startswith(HEALTH_PREFIX):
            return await continuation(details)
        meta = dict(details.invocation_metadata or ())
        if self.check.accepts(meta.get("authorization")):
            return await continuation(details)
        m.REJECTIONS.labels("unauthenticated").inc()
        return _deny(grpc.StatusCode.UNAUTHENTICATED, "missing or invalid bearer token (authorization metadata)")


def peer_identities(context: grpc.aio.ServicerContext) -> set[str]:
    """Common name and subject alternative names of the client certificate (empty without mTLS)."""
    auth = context.auth_context() or {}
    return {v.decode(errors="replace") for k in IDENTITY_KEYS for v in auth.get(k, ())}


def allowed(context: grpc.aio.ServicerContext, allow: frozenset[str]) -> bool:
    return not allow or bool(peer_identities(context) & allow)
