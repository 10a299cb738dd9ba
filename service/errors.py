"""Domain errors carrying their gRPC status code (mapped once, in the servicer)."""

from __future__ import annotations

import grpc


class ServiceError(Exception):
    """An RPC-level failure: `code` the gRPC status, `reason` the srefiner_rejections_total label."""

    def __init__(self, code: grpc.StatusCode, message: str, reason: str | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.reason = reason


class ContractError(RuntimeError):
    """A loaded ONNX model does not match model.io_spec, or its sidecar JSON does not match the file."""


class ServerUnavailable(ConnectionError):
    """A client command found no server (or no metrics endpoint) answering at the address it was given."""
