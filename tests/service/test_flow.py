"""Overload, deadlines, cancellation, health transitions, metrics and a bounded concurrent load."""

from __future__ import annotations

import asyncio
import os
import sys
import threading
import time
import urllib.request
from concurrent.futures import ThreadPoolExecutor

import grpc
import pytest
from grpc_health.v1 import health_pb2, health_pb2_grpc
from svc_helpers import metric, synthetic_scene

from service._proto import refiner_pb2 as pb
from service.config import MAX_NICE
from service.server import nicer_thread

SERVING = health_pb2.HealthCheckResponse.SERVING
NOT_SERVING = health_pb2.HealthCheckResponse.NOT_SERVING
REQ = pb.RefineRequest(scenes=[synthetic_scene("q", agents=3)])
LINUX_ONLY = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice values are Linux's")


def _ran(model: str = "refiner") -> float:
    return metric("srefiner_batch_scenes_count", model=model)


def _wait(cond, timeout: float = 5.0) -> None:  # noqa: ANN001
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "condition not reached"
        time.sleep(0.01)


def _idle() -> bool:
    return metric("srefiner_queue_depth") == 0 and metric("srefiner_inflight_requests") == 0


def test_full_queue_is_resource_exhausted_at_once(make_server):
    srv = make_server(max_queue=2)
    gate = srv.hold("refiner")
    before = metric("srefiner_rejections_total", reason="queue_full")
    running = srv.stub.Refine.future(REQ, timeout=10)
    assert gate.entered.wait(5)  # the first batch is on the executor, held there
    queued = [srv.stub.Refine.future(REQ, timeout=10) for _ in range(2)]
    _wait(lambda: metric("srefiner_queue_depth") == 2)
    with pytest.raises(grpc.RpcError) as e:
        srv.stub.Refine(REQ, timeout=10)
    assert e.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
    assert not running.done()  # refused while the batch ahead is still held: at once, not after it
    assert metric("srefiner_rejections_total", reason="queue_full") == before + 1
    gate.open()
    assert all(f.result().results[0].status.code == 0 for f in [running, *queued])


def test_deadline_expired_in_queue_is_dropped_not_run(make_server):
    srv = make_server()
    gate = srv.hold("refiner")
    before_deadline, before_ran = metric("srefiner_rejections_total", reason="deadline"), _ran()
    first = srv.stub.Refine.future(REQ, timeout=10)
    assert gate.entered.wait(5)
    with pytest.raises(grpc.RpcError) as e:  # queued behind the held batch until its deadline passes
        srv.stub.Refine(REQ, timeout=0.15)
    assert e.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED
    gate.open()
    first.result()
    _wait(lambda: metric("srefiner_rejections_total", reason="deadline") == before_deadline + 1)
    _wait(_idle)
    assert _ran() == before_ran + 1  # only the first request's batch ran
    assert metric("srefiner_requests_total", method="Refine", code="DEADLINE_EXCEEDED") >= 1


def test_deadline_that_cannot_be_met_is_refused_without_running(make_server):
    srv = make_server()
    srv.slow_down("refiner", 0.3)
    srv.stub.Refine(REQ, timeout=10)  # teaches the cost model that this batch takes ~0.3 s
    before, before_ran = metric("srefiner_rejections_total", reason="deadline"), _ran()
    with pytest.raises(grpc.RpcError) as e:  # idle server, fresh estimate 0.3 s > 0.2 s: dropped at dequeue
        srv.stub.Refine(REQ, timeout=0.2)
    assert e.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED
    assert "estimated" in e.value.details()  # the server refused it, the client deadline did not fire
    first = srv.stub.Refine.future(REQ, timeout=10)
    _wait(lambda: srv.server.state.refine.ahead_s() > 0)
    with pytest.raises(grpc.RpcError) as e:  # work running ahead: refused at admission
        srv.stub.Refine(REQ, timeout=0.4)
    assert e.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED and "queued ahead" in e.value.details()
    first.result()
    assert metric("srefiner_rejections_total", reason="deadline") == before + 2
    assert _ran() == before_ran + 1


def test_cancelled_call_is_dropped(make_server):
    srv = make_server()
    gate = srv.hold("refiner")
    before_c, before_ran = metric("srefiner_rejections_total", reason="cancelled"), _ran()
    first = srv.stub.Refine.future(REQ, timeout=10)
    assert gate.entered.wait(5)
    second = srv.stub.Refine.future(REQ, timeout=10)
    _wait(lambda: metric("srefiner_queue_depth") == 1)
    assert second.cancel()
    # the server has seen the cancellation before the worker is free (the next batch may already wait on the
    # executor, where a job cancelled by then is dropped at its start)
    _wait(lambda: metric("srefiner_rejections_total", reason="cancelled") == before_c + 1)
    gate.open()
    first.result()
    _wait(_idle)
    assert _ran() == before_ran + 1
    assert metric("srefiner_requests_total", method="Refine", code="CANCELLED") >= 1


def _health(channel, service: str) -> int:
    return health_pb2_grpc.HealthStub(channel).Check(health_pb2.HealthCheckRequest(service=service), timeout=5).status


def test_health_not_serving_until_warm_then_not_serving_on_drain(make_server, monkeypatch):
    from service import engine

    load, loading = engine.Engine.load, threading.Event()

    def held_load(*args):  # noqa: ANN002
        assert loading.wait(30), "the test never let the models load"
        return load(*args)

    monkeypatch.setattr(engine.Engine, "load", staticmethod(held_load))
    srv = make_server(ready=False, drain_delay_s=0.6)
    ch = srv.channel
    assert _health(ch, "") == NOT_SERVING
    assert _health(ch, "srefiner.v1.RefinerService") == NOT_SERVING
    assert _health(ch, "liveness") == SERVING
    assert metric("srefiner_ready") == 0
    with pytest.raises(grpc.RpcError) as e:
        srv.stub.Refine(REQ, timeout=5)
    assert e.value.code() == grpc.StatusCode.UNAVAILABLE
    loading.set()
    srv.wait_ready()
    assert _health(ch, "") == SERVING and _health(ch, "srefiner.v1.RefinerService") == SERVING
    assert metric("srefiner_ready") == 1
    fut = asyncio.run_coroutine_threadsafe(srv.server.stop(), srv.loop)
    _wait(lambda: metric("srefiner_ready") == 0)
    assert _health(ch, "") == NOT_SERVING
    assert _health(ch, "liveness") == SERVING  # live while draining
    assert srv.stub.Refine(REQ, timeout=5).results[0].status.code == 0  # still admitted during drain delay
    fut.result(10)


def test_metrics_increase_and_are_exported(server):
    labels = {"method": "Refine"}
    before = {
        "ok": metric("srefiner_requests_total", code="OK", **labels),
        "req": metric("srefiner_request_latency_seconds_count", **labels),
        "scene": metric("srefiner_scene_latency_seconds_count", agents="1-8", **labels),
        "scene17": metric("srefiner_scene_latency_seconds_count", agents="17-32", **labels),
        "inf": metric("srefiner_inference_seconds_count", model="refiner"),
        "queue": metric("srefiner_queue_time_seconds_count", model="refiner"),
    }
    req = pb.RefineRequest(scenes=[synthetic_scene("a", agents=5), synthetic_scene("b", agents=20)])
    server.stub.Refine(req, timeout=10)
    assert metric("srefiner_requests_total", code="OK", **labels) == before["ok"] + 1
    assert metric("srefiner_request_latency_seconds_count", **labels) == before["req"] + 1
    assert metric("srefiner_scene_latency_seconds_count", agents="1-8", **labels) == before["scene"] + 1
    assert metric("srefiner_scene_latency_seconds_count", agents="17-32", **labels) == before["scene17"] + 1
    # 5 and 20 agents: padding the first to 20 would triple its slots, so the two scenes run as two batches
    assert metric("srefiner_inference_seconds_count", model="refiner") == before["inf"] + 2
    assert metric("srefiner_queue_time_seconds_count", model="refiner") == before["queue"] + 2
    text = urllib.request.urlopen(f"http://127.0.0.1:{server.server.metrics_port}/metrics", timeout=5).read().decode()
    for name in (
        "srefiner_scene_latency_seconds_bucket",
        "srefiner_request_latency_seconds",
        "srefiner_queue_time_seconds",
        "srefiner_inference_seconds",
        "srefiner_batch_scenes",
        "srefiner_batch_agents",
        "srefiner_queue_depth",
        "srefiner_inflight_requests",
        "srefiner_requests_total",
        "srefiner_rejections_total",
        "srefiner_nonfinite_outputs_total",
        "srefiner_ready",
        "srefiner_model_info",
    ):
        assert name in text, name
    assert 'srefiner_model_info{inter_op_threads="1",intra_op_threads="1",model="refiner"' in text


def test_model_info(server):
    info = server.stub.GetModelInfo(pb.GetModelInfoRequest(), timeout=5)
    assert (info.history_steps, info.future_steps, info.num_modes) == (10, 30, 6)
    assert info.max_agents == 128 and info.refiner.version == "test-0" and len(info.baseline.sha256) == 64
    assert (info.max_agents_per_request, info.max_agent_lane_pairs_per_request) == (1024, 262_144)
    assert info.max_lane_points_per_scene == 65_536 and info.max_abs_coordinate_m == 1e5


def test_request_limits_are_refused_before_any_model_work(server):
    from model import io_spec

    before = _ran()
    many_agents = pb.RefineRequest(scenes=[synthetic_scene(f"a{i}", agents=128, lanes=1) for i in range(9)])
    with pytest.raises(grpc.RpcError) as e:
        server.stub.Refine(many_agents, timeout=10)
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT and "1152 agents in all > limit 1024" in e.value.details()
    # 2 scenes x 128 agents x 1,023 lane pieces (341 lanes of 3 pieces) = 261,888 pairs, under the limit of
    # 262,144; a third scene with 9 pieces takes the request over it
    at_limit = [synthetic_scene(f"p{i}", agents=128, lanes=io_spec.MAX_LANES // 3, seed=i) for i in range(2)]
    over = pb.RefineRequest(scenes=[*at_limit, synthetic_scene("p2", agents=128, lanes=3)])
    with pytest.raises(grpc.RpcError) as e:
        server.stub.Refine(over, timeout=10)
    assert e.value.code() == grpc.StatusCode.INVALID_ARGUMENT and "agent x lane-piece pairs" in e.value.details()
    assert _ran() == before


def test_bounded_concurrent_load_batches_requests(server):
    before_batches = _ran()
    reqs = [pb.RefineRequest(scenes=[synthetic_scene(f"c{i}", agents=2 + i % 30, seed=i)]) for i in range(160)]
    with ThreadPoolExecutor(8) as pool:
        results = list(pool.map(lambda r: server.stub.Refine(r, timeout=10), reqs))
    assert all(r.results[0].status.code == 0 for r in results)
    assert [len(r.results[0].agents) for r in results] == [2 + i % 30 for i in range(160)]
    assert _ran() - before_batches < 160  # micro-batching merged concurrent requests


def test_lone_request_on_an_idle_server_does_not_wait_for_company(make_server):
    # max_queue_delay lets a burst share a batch while every worker has one; on an idle server a lone
    # request runs at once (the rule before session 19 held each one for the full delay: >= 1.5 s here)
    st = make_server(max_queue_delay_ms=500.0, inference_workers=2)
    st.stub.Refine(REQ, timeout=10)
    queued = metric("srefiner_queue_time_seconds_sum", model="refiner")
    t0 = time.monotonic()
    for _ in range(3):
        assert st.stub.Refine(REQ, timeout=10).results[0].status.code == 0
    assert time.monotonic() - t0 < 1.0
    assert metric("srefiner_queue_time_seconds_sum", model="refiner") - queued < 0.3


def test_a_finished_worker_starts_the_next_batch_without_the_event_loop(make_server):
    # the next batch is handed to the executor while the worker is busy, so it runs even while the event loop is
    # blocked (with one slot per worker it waited for the loop to form and hand it over: 2-3 ms per batch at load)
    srv = make_server()  # one inference worker
    gate = srv.hold("refiner")
    first = srv.stub.Refine.future(REQ, timeout=10)
    assert gate.entered.wait(5)
    second = srv.stub.Refine.future(pb.RefineRequest(scenes=[synthetic_scene("n", agents=5)]), timeout=10)
    _wait(lambda: srv.server.state.refine.handed() == 2)  # the second batch waits in the executor's queue
    assert metric("srefiner_queue_depth") == 1  # and counts as queued until a worker starts it
    blocked = threading.Event()

    def block_loop() -> None:
        blocked.set()
        time.sleep(1.5)

    before = _ran()
    srv.loop.call_soon_threadsafe(block_loop)
    assert blocked.wait(5)
    gate.open()
    _wait(lambda: _ran() >= before + 2, timeout=1.2)  # both batches ran while the loop was still blocked
    assert first.result().results[0].status.code == 0 and second.result().results[0].status.code == 0


def test_while_every_worker_is_busy_a_batch_waits_for_company(make_server):
    srv = make_server(max_queue_delay_ms=400.0)  # one inference worker
    gate = srv.hold("refiner")
    first = srv.stub.Refine.future(REQ, timeout=10)
    assert gate.entered.wait(5)
    before = _ran()
    second = srv.stub.Refine.future(REQ, timeout=10)
    time.sleep(0.1)  # well inside the 400 ms the second waits for company
    third = srv.stub.Refine.future(REQ, timeout=10)
    _wait(lambda: srv.server.state.refine.handed() == 2)
    gate.open()
    assert all(f.result().results[0].status.code == 0 for f in (first, second, third))
    _wait(_idle)
    assert _ran() == before + 2  # the first batch, then the second and third together


def _worker_nice(st) -> list[int]:  # noqa: ANN001
    """Nice values of this server's inference threads, read from the kernel."""
    threads = list(st.server.executor._threads)  # ThreadPoolExecutor's own set of its threads
    return [os.getpriority(os.PRIO_PROCESS, t.native_id) for t in threads if t.native_id]


@LINUX_ONLY
@pytest.mark.parametrize("delta", [0, 7])
def test_inference_threads_run_nicer_than_the_event_loop(make_server, delta):
    # the event loop (accept, decode, answer) must not wait for a core behind the inference threads
    base = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    st = make_server(worker_nice=delta, inference_workers=2)
    reqs = [pb.RefineRequest(scenes=[synthetic_scene(f"n{i}", agents=3, seed=i)]) for i in range(8)]
    with ThreadPoolExecutor(4) as pool:  # enough at once that both workers start
        assert all(r.results[0].status.code == 0 for r in pool.map(lambda r: st.stub.Refine(r, timeout=10), reqs))
    nice = _worker_nice(st)
    assert nice and set(nice) == {min(MAX_NICE, base + delta)}
    loop_tid = st.thread.native_id  # the server's event loop thread keeps the process's priority
    assert loop_tid is not None and os.getpriority(os.PRIO_PROCESS, loop_tid) == base


@LINUX_ONLY
def test_nicer_thread_at_the_lowest_priority_stays_there_without_error():
    seen: list[int] = []

    def run() -> None:
        nicer_thread(MAX_NICE)
        nicer_thread(MAX_NICE)  # already at the cap: stays there, no error
        seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))

    t = threading.Thread(target=run)
    t.start()
    t.join(5)
    assert seen == [MAX_NICE]
