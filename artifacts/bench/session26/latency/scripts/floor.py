"""floor.py MODE PORT: a RefinerService/Refine stand-in that does no refining, to measure what gRPC Python alone
costs per request at the issue's load (session 26, issue 14).

MODE bytes: request bytes in, one fixed serialised RefineResponse out (the framework's floor: grpc.aio, HTTP/2,
           the event loop). MODE parse: the same, after parsing the request with the generated RefineRequest.
The response is one SceneResult of 10 agents x K x T x 2 floats (the size of a real one, status OK), written with
the server's own encoder (`service.codec.encode_result`). Counts its calls; prints them at SIGTERM.
"""

from __future__ import annotations

import asyncio
import signal
import sys

import grpc
import numpy as np

from service import codec
from service._proto import refiner_pb2 as pb

METHOD = "Refine"


def response_bytes(agents: int = 10) -> bytes:
    res = pb.SceneResult(scene_id="floor")
    res.status.code = 0
    codec.encode_result(res, np.arange(agents), np.zeros((agents, codec.K, codec.T, 2), np.float32))
    return pb.RefineResponse(results=[res]).SerializeToString()


async def serve(mode: str, port: int) -> None:
    body, calls = response_bytes(), [0]

    async def refine(request: bytes, context: grpc.aio.ServicerContext) -> bytes:
        if mode == "parse":
            pb.RefineRequest.FromString(request)
        calls[0] += 1
        return body

    handler = grpc.unary_unary_rpc_method_handler(refine)  # no (de)serialisers: bytes in, bytes out
    name = pb.DESCRIPTOR.services_by_name["RefinerService"].full_name
    server = grpc.aio.server()
    server.add_generic_rpc_handlers((grpc.method_handlers_generic_handler(name, {METHOD: handler}),))
    server.add_insecure_port(f"127.0.0.1:{port}")
    await server.start()
    print("listening", flush=True)
    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    await stop.wait()
    await server.stop(0)
    print("calls", calls[0], flush=True)


if __name__ == "__main__":
    asyncio.run(serve(sys.argv[1], int(sys.argv[2])))
