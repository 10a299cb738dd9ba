"""`srefiner serve` / `python -m service`: flags override env SREFINER_*, which override defaults."""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
from collections.abc import Sequence

from service.config import ServiceConfig, load_config


def add_serve_args(p: argparse.ArgumentParser) -> None:
    """Every flag defaults to None so that env SREFINER_* and then ServiceConfig defaults apply."""
    p.add_argument("--host", help="bind address (default 127.0.0.1)")
    p.add_argument("--port", type=int, help="gRPC port (default 50051; 0 = any free port)")
    p.add_argument("--metrics-port", type=int, help="Prometheus port (default 9464; negative = off)")
    p.add_argument("--model-dir", help="dir with baseline/refiner .onnx + .json (default <repo>/artifacts)")
    p.add_argument("--intra-op-threads", type=int, help="onnxruntime intra-op threads (default 1)")
    p.add_argument("--inter-op-threads", type=int, help="onnxruntime inter-op threads (default 1)")
    p.add_argument("--inference-workers", type=int, help="batches run at once (default 2, one per core here)")
    p.add_argument(
        "--worker-nice",
        type=int,
        help="inference threads this much nicer than the process, so the event loop gets a core first (default 10)",
    )
    p.add_argument(
        "--max-batch-scenes",
        type=int,
        help="scene cap per batch; a larger request is split over the workers (default 4)",
    )
    p.add_argument("--max-batch-agents", type=int, help="agent cap per batch; larger requests are split (default 256)")
    p.add_argument(
        "--max-batch-padding",
        type=float,
        help="scenes share a batch while padding adds at most this fraction of agent slots (default 0.1)",
    )
    p.add_argument(
        "--max-queue-delay-ms",
        type=float,
        help="max wait for a batch to fill while every worker has one; idle: none (default 2)",
    )
    p.add_argument("--max-queue", type=int, help="max queued scenes; beyond: RESOURCE_EXHAUSTED (default 256)")
    p.add_argument("--max-queue-wait-ms", type=float, help="shed when the work ahead is estimated longer (default 800)")
    p.add_argument(
        "--overload-queue-wait-ms",
        type=float,
        help="the same limit under sustained overload, demand >= 1.5x capacity (default 20)",
    )
    p.add_argument("--grace-s", type=float, help="drain limit on SIGTERM (default 10)")
    p.add_argument("--drain-delay-s", type=float, help="readiness NOT_SERVING before refusing work (default 0)")
    p.add_argument("--max-message-bytes", type=int, help="gRPC max send/receive message (default 32 MiB)")
    p.add_argument("--tls-cert", help="server certificate (PEM); with --tls-key enables TLS")
    p.add_argument("--tls-key", help="server private key (PEM)")
    p.add_argument("--tls-client-ca", help="CA bundle for client certificates: enables mTLS")
    p.add_argument("--tls-client-allow", help="mTLS: comma-separated client identities (CN or SAN) allowed")
    p.add_argument("--token-file", help="bearer tokens, one per line: every RPC but health needs one")
    p.add_argument("--metrics-host", help="bind address of /metrics (default: --host)")
    p.add_argument("--health-port", type=int, help="plaintext health-only port for probes (default: none)")
    p.add_argument("--reflection", action="store_const", const=True, help="enable gRPC server reflection")
    p.add_argument(
        "--reuse-port",
        action="store_const",
        const=True,
        help="SO_REUSEPORT: several server processes share the port (one per core)",
    )
    p.add_argument("--max-concurrent-streams", type=int, help="RPCs in flight per connection (default 64)")
    p.add_argument(
        "--lane-cache", type=int, help="decoded lane lists kept, keyed by their bytes (default 256; 0 = off)"
    )
    p.add_argument("--max-connection-age-s", type=float, help="close connections after this age (default 300)")
    p.add_argument("--max-connection-age-grace-s", type=float, help="grace for RPCs of an aged connection (30)")


def config_from_args(args: argparse.Namespace) -> ServiceConfig:
    return load_config({k: v for k, v in vars(args).items() if k not in ("func", "command")})


async def serve(cfg: ServiceConfig) -> None:
    """Run until SIGTERM/SIGINT, then drain (readiness first) and stop."""
    from service.server import RefinerServer

    server = RefinerServer(cfg)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    port = await server.start()
    print(f"srefiner serve: listening on {cfg.host}:{port} metrics={server.metrics_port}", flush=True)
    loading = asyncio.ensure_future(server.wait_ready())
    stopping = asyncio.ensure_future(stop.wait())
    await asyncio.wait({loading, stopping}, return_when=asyncio.FIRST_COMPLETED)
    if loading.done() and loading.exception() is not None:
        await server.stop()
        raise SystemExit(f"srefiner serve: model loading failed: {loading.exception()}")
    if loading.done():
        print("srefiner serve: ready", flush=True)
        await stopping
    await server.stop()
    print("srefiner serve: stopped", flush=True)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    asyncio.run(serve(config_from_args(args)))
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser("serve", help="run the gRPC refinement service (torch-free)")
    add_serve_args(p)
    p.set_defaults(func=run)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m service", description=__doc__)
    add_serve_args(parser)
    return run(parser.parse_args(argv))
