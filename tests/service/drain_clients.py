"""Child process of test_sigterm: N client threads call Refine until a deadline; prints the status codes as JSON.

Run in its own process so that a crash of grpcio's client threads (a rare segfault at channel shutdown while the
server goes away) ends this process, not the test session, and the test can tell it from a server fault.
Usage: python drain_clients.py PORT SECONDS THREADS
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import grpc
from svc_helpers import synthetic_scene

from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc
from service.client import channel_options


def client(port: int, stop_at: float, req: pb.RefineRequest) -> list[str]:
    """Calls until `stop_at` with the shipped balanced channel config; the code of every call."""
    codes: list[str] = []
    with grpc.insecure_channel(f"127.0.0.1:{port}", channel_options(balanced=True)) as ch:
        stub = pb_grpc.RefinerServiceStub(ch)
        while time.monotonic() < stop_at:
            try:
                stub.Refine(req, timeout=5)
                codes.append("OK")
            except grpc.RpcError as e:
                codes.append(e.code().name)
                time.sleep(0.01)
    return codes


def main(port: int, seconds: float, threads: int) -> None:
    req = pb.RefineRequest(scenes=[synthetic_scene("d", agents=8)])
    stop_at = time.monotonic() + seconds
    print("started", flush=True)  # the parent times its SIGTERM from here
    with ThreadPoolExecutor(threads) as pool:
        results = list(pool.map(lambda _: client(port, stop_at, req), range(threads)))
    print(json.dumps([c for codes in results for c in codes]), flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]))
