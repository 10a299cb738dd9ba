"""Scale-out as gRPC clients see it: three `srefiner serve` replicas on 127.0.0.1, one client channel over all
three with the shipped service config (round_robin, health checking, retry on UNAVAILABLE). Calls spread
evenly (counted by each replica's own metrics), and stopping one replica mid-load (SIGTERM, drain) fails no
call."""

from __future__ import annotations

import signal
import threading
import time

import grpc
import pytest
from svc_helpers import free_port, scrape, start_subprocess_server, stop_subprocess, synthetic_scene

from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc
from service.client import channel_options

OK_REFINES = r'srefiner_requests_total\{code="OK",method="Refine"\}'


@pytest.fixture
def replicas(model_dir):  # noqa: ANN001, ANN201
    started = []
    try:
        for _ in range(3):
            metrics_port = free_port()
            proc, port = start_subprocess_server(model_dir, metrics_port, "--grace-s", "10", drain_delay_s=0.5)
            started.append((proc, port, metrics_port))
        yield started
    finally:
        for proc, _, _ in started:
            stop_subprocess(proc)


def _channel(replicas) -> grpc.Channel:  # noqa: ANN001
    target = "ipv4:" + ",".join(f"127.0.0.1:{port}" for _, port, _ in replicas)
    ch = grpc.insecure_channel(target, channel_options(balanced=True))
    grpc.channel_ready_future(ch).result(timeout=10)
    return ch


@pytest.mark.integration
def test_round_robin_spreads_calls_evenly_over_three_replicas(replicas):
    req = pb.RefineRequest(scenes=[synthetic_scene("rr", agents=4)])
    with _channel(replicas) as ch:
        stub = pb_grpc.RefinerServiceStub(ch)
        time.sleep(0.5)  # every subchannel connected and its health watch SERVING
        for _ in range(300):
            assert stub.Refine(req, timeout=5).results[0].status.code == 0
    counts = [scrape(m, OK_REFINES) for _, _, m in replicas]
    assert sum(counts) == 300
    assert all(80 <= c <= 120 for c in counts), counts  # within +-20 % of 100 each


@pytest.mark.integration
def test_stopping_one_replica_mid_load_fails_no_call(replicas):
    req = pb.RefineRequest(scenes=[synthetic_scene("st", agents=4)])
    codes: list[str] = []
    stop = threading.Event()

    def client(stub: pb_grpc.RefinerServiceStub) -> None:
        while not stop.is_set():
            try:
                stub.Refine(req, timeout=5)
                codes.append("OK")
            except grpc.RpcError as e:
                codes.append(e.code().name)

    with _channel(replicas) as ch:
        stub = pb_grpc.RefinerServiceStub(ch)
        time.sleep(0.5)
        threads = [threading.Thread(target=client, args=(stub,)) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(1.0)
        victim, _, victim_metrics = replicas[0]
        served_before = scrape(victim_metrics, OK_REFINES)
        victim.send_signal(signal.SIGTERM)
        assert victim.wait(timeout=15) == 0
        after_stop = len(codes)
        time.sleep(1.0)  # load continues on the two others
        stop.set()
        for t in threads:
            t.join(timeout=10)
    assert served_before > 0
    assert len(codes) - after_stop > 20  # calls kept flowing after the replica went away
    assert set(codes) == {"OK"}, {c: codes.count(c) for c in set(codes)}
    survivors = [scrape(m, OK_REFINES) for _, _, m in replicas[1:]]
    assert sum(survivors) + served_before <= len(codes) and min(survivors) > 0


def test_processes_share_a_port_only_with_reuse_port(make_server):
    """--reuse-port: one process per core on one port (the kernel spreads connections); without it a second
    server on a taken port fails at start instead of silently sharing it."""
    port = free_port()
    first = make_server(port=port, reuse_port=True)
    second = make_server(port=port, reuse_port=True)
    assert first.port == second.port == port
    with pytest.raises(RuntimeError, match="bind"):
        make_server(port=port)
