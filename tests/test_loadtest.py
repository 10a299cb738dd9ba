"""`srefiner loadtest --channels`: each channel is its own connection, so SO_REUSEPORT can spread them."""

from __future__ import annotations

import asyncio

import grpc
import pytest

from service._proto import refiner_pb2 as pb
from tools.loadtest import METHOD, run_load


async def _peers_seen(channels: int, concurrency: int) -> tuple[dict, set[str]]:
    """run_load against a bare grpc.aio server that answers Refine with one OK result and records each call's
    peer (the client's address and port: one per TCP connection)."""
    peers: set[str] = set()
    answer = pb.RefineResponse(results=[pb.SceneResult()]).SerializeToString()

    async def refine(body: bytes, context: grpc.aio.ServicerContext) -> bytes:
        peers.add(context.peer())
        return answer

    service, method = METHOD.strip("/").split("/")
    handler = grpc.method_handlers_generic_handler(service, {method: grpc.unary_unary_rpc_method_handler(refine)})
    server = grpc.aio.server()
    server.add_generic_rpc_handlers((handler,))
    port = server.add_insecure_port("127.0.0.1:0")
    await server.start()
    try:
        body = pb.RefineRequest(scenes=[pb.Scene(scene_id="s")]).SerializeToString()
        report = await run_load(f"127.0.0.1:{port}", [body], concurrency, 0.3, channels=channels)
    finally:
        await server.stop(None)
    return report, peers


@pytest.mark.parametrize("channels", [1, 3])
def test_each_channel_is_one_connection(channels):
    report, peers = asyncio.run(_peers_seen(channels, concurrency=6))
    assert report["ok_requests"] > 10 and report["errors"] == {}
    assert report["scenes"] == report["ok_requests"]
    assert len(peers) == channels, peers


def test_histograms_of_several_processes_are_summed():
    """`--metrics-url` given once per process: the per-scene histogram's sum and count over all of them."""
    import threading
    from http.server import BaseHTTPRequestHandler, HTTPServer

    from tools.loadtest import _all_totals

    def exposition(total: float, count: int) -> bytes:
        lines = [
            "# TYPE srefiner_scene_latency_seconds histogram",
            f'srefiner_scene_latency_seconds_sum{{agents="1-8",method="Refine"}} {total}',
            f'srefiner_scene_latency_seconds_count{{agents="1-8",method="Refine"}} {count}',
            f'srefiner_scene_latency_seconds_sum{{agents="1-8",method="Predict"}} {100 * total}',
            f'srefiner_scene_latency_seconds_count{{agents="1-8",method="Predict"}} {100 * count}',
        ]
        return ("\n".join(lines) + "\n").encode()

    servers: list[HTTPServer] = []
    try:
        for body in (exposition(0.5, 10), exposition(0.25, 4)):

            class Handler(BaseHTTPRequestHandler):
                payload = body

                def do_GET(self) -> None:
                    self.send_response(200)
                    self.end_headers()
                    self.wfile.write(self.payload)

                def log_message(self, *args: object) -> None:
                    pass

            srv = HTTPServer(("127.0.0.1", 0), Handler)
            threading.Thread(target=srv.serve_forever, daemon=True).start()
            servers.append(srv)
        urls = [f"http://127.0.0.1:{s.server_address[1]}/metrics" for s in servers]
        assert _all_totals(urls) == pytest.approx((0.75, 14.0))
        assert _all_totals(urls[:1]) == pytest.approx((0.5, 10.0))
    finally:
        for s in servers:
            s.shutdown()
            s.server_close()
