#!/usr/bin/env python3
"""Minimal grpc_health_probe: exit 0 iff grpc.health.v1 Check(service) answers SERVING.

Used by the image HEALTHCHECK. Address defaults to 127.0.0.1:$SREFINER_HEALTH_PORT (the plaintext health-only
port) when set, else 127.0.0.1:$SREFINER_PORT (50051).
Usage: srefiner-health [--addr HOST:PORT] [--service NAME] [--timeout SECONDS]
"""

from __future__ import annotations

import argparse
import os
import sys

import grpc
from grpc_health.v1 import health_pb2, health_pb2_grpc


def check(addr: str, service: str, timeout: float) -> str:
    """Return the status name that the server reports for `service`."""
    with grpc.insecure_channel(addr) as channel:
        reply = health_pb2_grpc.HealthStub(channel).Check(
            health_pb2.HealthCheckRequest(service=service), timeout=timeout
        )
    return health_pb2.HealthCheckResponse.ServingStatus.Name(reply.status)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="srefiner-health", description=__doc__)
    port = os.environ.get("SREFINER_HEALTH_PORT") or os.environ.get("SREFINER_PORT", "50051")
    parser.add_argument("--addr", default=f"127.0.0.1:{port}")
    parser.add_argument("--service", default="srefiner.v1.RefinerService")
    parser.add_argument("--timeout", type=float, default=3.0)
    args = parser.parse_args(argv)
    try:
        status = check(args.addr, args.service, args.timeout)
    except grpc.RpcError as e:
        print(f"health {args.addr} {args.service!r}: {e.code().name}", file=sys.stderr)
        return 1
    print(f"health {args.addr} {args.service!r}: {status}")
    return 0 if status == "SERVING" else 1


if __name__ == "__main__":
    raise SystemExit(main())
