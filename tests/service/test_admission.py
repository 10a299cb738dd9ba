"""Admission: the online cost model, request splitting, the lock-out sequence that used to
refuse every small request after one large one, and bursts served where sustained overload is shed."""

from __future__ import annotations

import os
import time

import grpc
import numpy as np
import pytest
from svc_helpers import metric, synthetic_scene

from service._proto import refiner_pb2 as pb
from service.batcher import BatchLimits, split_jobs
from service.codec import SceneArrays
from service.cost import CostModel, Demand, usable_cores


def test_cost_model_learns_each_size_class_and_follows_recent_batches():
    cost = CostModel(decay=0.5)
    assert cost.seconds(1000) == 0.0  # nothing measured: no basis to refuse anything
    cost.observe(8, 0.004)  # 0.5 ms per slot at 8 slots
    cost.observe(512, 0.256)  # 0.5 ms per slot at 512
    cost.observe(512, 0.512)  # then 1 ms: the class average moves half-way (decay 0.5)
    assert cost.seconds(8) == pytest.approx(0.004)
    assert cost.seconds(600) == pytest.approx(600 * 0.75e-3)  # 512..1023 share a class
    assert cost.seconds(40) == pytest.approx(40 * 0.5e-3)  # class 32..63 unmeasured: nearest is 8..15
    assert cost.seconds(1024, batches=2) == pytest.approx(1024 * 0.75e-3)  # two batches of 512


def test_one_maximal_batch_does_not_pin_the_estimate_of_small_ones():
    cost = CostModel()
    cost.observe(1024, 7.6)  # one maximal batch: 7.4 ms per slot
    assert cost.seconds(10) == pytest.approx(7.6 / 1024 * 10)  # < 0.1 s: a 1 s request is admitted
    cost.observe(10, 0.002)
    assert cost.seconds(10) == pytest.approx(0.002)  # judged by its own class from its first run on


class _Clock:
    """A fake CPU clock the test advances by hand."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _one_core() -> tuple[Demand, _Clock, _Clock]:
    """A Demand for one worker on one core, with fake process and model CPU clocks."""
    process, model = _Clock(), _Clock()
    return Demand(workers=1, cores=1.0, model_cpu=model, cpu_clock=process), process, model


def _offer(d: Demand, process: _Clock, model: _Clock, t0: float, rate: float, seconds: float, served: float) -> float:
    """One-scene requests (3 ms of model, wall and CPU) offered at `rate` per second for `seconds` from `t0`, of
    which `served` per second run (and cost 1 ms of CPU outside the model) and the rest are refused (0.3 ms);
    returns the end time."""
    n, owed = int(rate * seconds), 0.0
    for i in range(n):
        owed += served / rate
        if owed >= 1.0:
            owed -= 1.0
            model.t += 0.003
            process.t += 0.003 + 0.001
            d.ran(0.003)
        else:
            process.t += 0.0003
        d.arrive(t0 + i / rate, 0.003)
    return t0 + n / rate


def test_demand_counts_the_cpu_a_request_costs_outside_the_model():
    """One worker on one core, 3 ms of model and 1 ms outside it per served scene, 0.3 ms per refusal: 500
    requests/s, of which the core serves 230 (1 s of CPU per second). Pricing scenes by the model alone reads
    500 x 3 ms = 1.5x; counting the CPU outside the model it reads 500 x (3 + 0.62) ms = 1.81x."""
    d, process, model = _one_core()
    t = _offer(d, process, model, 0.0, 500.0, 1.0, served=230.0)
    assert d.overhead_s == pytest.approx((230 * 0.001 + 270 * 0.0003) / 500, rel=0.05)
    assert d.cpu_per_wall == pytest.approx(1.0)
    assert d.ratio(t) == pytest.approx(500 * (0.003 + d.overhead_s), rel=0.03) and d.overloaded(t)
    t = _offer(d, process, model, t, 125.0, 1.0, served=125.0)  # then half of capacity, all served
    assert d.overhead_s == pytest.approx(0.001, rel=0.05)
    assert d.ratio(t) == pytest.approx(0.5, rel=0.05) and not d.overloaded(t)


def test_demand_prices_a_model_that_waits_by_its_cpu_not_its_wall_time():
    """A model whose runs take 3 ms of wall time and no CPU (it waits, e.g. on an accelerator): the CPU term
    counts only the 1 ms per request outside it."""
    process, model = _Clock(), _Clock()
    d = Demand(workers=4, cores=1.0, model_cpu=model, cpu_clock=process)
    for i in range(250):  # 500 requests/s for 0.5 s, all served
        process.t += 0.001
        d.ran(0.003)
        d.arrive(i / 500, 0.003)
    assert d.cpu_per_wall == 0.0 and d.overhead_s == pytest.approx(0.001, rel=0.05)
    assert d.ratio(0.5) == pytest.approx(500 * 0.001, rel=0.05)  # CPU 0.5x (workers: 500 x 3 ms / 4 = 0.375x)


def test_demand_with_more_cores_than_workers_is_bound_by_the_workers():
    process, model = _Clock(), _Clock()
    d = Demand(workers=1, cores=4.0, model_cpu=model, cpu_clock=process)
    t = _offer(d, process, model, 0.0, 500.0, 1.0, served=330.0)  # 1 worker: 330 x 3 ms of it per second
    assert d.ratio(t) == pytest.approx(500 * 0.003, rel=0.03) and d.overloaded(t)  # workers: 1.5x; CPU: ~0.45x


def test_demand_does_not_learn_a_request_cost_from_an_idle_server():
    d, process, model = _one_core()
    t = _offer(d, process, model, 0.0, 100.0, 1.0, served=100.0)
    process.t += 0.5  # an hour idle: health checks and scrapes used 0.5 s of CPU
    d.arrive(t + 3600.0, 0.003)
    assert d.overhead_s == pytest.approx(0.001, rel=0.05)
    assert d.ratio(t + 3600.0) == pytest.approx(0.004 / d.window_s)  # that one request alone in its window
    assert Demand(1, 1.0, model_cpu=lambda: 0.0).ratio(0.0) == 0.0  # nothing offered: no demand


def _burn(seconds: float) -> None:
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_the_pool_measures_its_workers_cpu_live_and_per_wall_second():
    """Through a real pool and batcher: a model that sleeps uses no CPU per wall second, one that computes uses
    ~1; the worker threads' CPU is read live, so a run counts while it is still running."""
    import asyncio
    import threading
    from concurrent.futures import ThreadPoolExecutor

    from service.batcher import MicroBatcher, WorkerPool

    async def run_ten(model) -> WorkerPool:
        pool = WorkerPool(ThreadPoolExecutor(1), 1, cores=1.0)
        batcher = MicroBatcher("refiner", model, pool, BatchLimits(4, 256, 0.0, 64, 1))
        batcher.start()
        for _ in range(10):  # 10 runs of 20 ms: the clocks are read at arrivals >= 20 ms apart
            batcher.arrive(1)
            await batcher.submit([_arrays(3)], None)
        batcher.arrive(1)
        await batcher.close()
        return pool

    idle = asyncio.run(run_ten(lambda scenes: (time.sleep(0.02), [None] * len(scenes))[1]))
    idle.executor.shutdown()
    assert idle.demand.cpu_per_wall < 0.2
    pool = asyncio.run(run_ten(lambda scenes: (_burn(0.02), [None] * len(scenes))[1]))
    assert pool.demand.cpu_per_wall > 0.8
    before = pool.worker_cpu_s()
    assert before >= 0.2  # ten runs of 20 ms
    started, done = threading.Event(), threading.Event()

    def long_run() -> None:  # a run of 50 ms of CPU that then waits to finish
        pool.on_worker()
        started.set()
        _burn(0.05)
        done.wait(5)

    future = pool.executor.submit(long_run)
    assert started.wait(5)
    time.sleep(0.2)  # the burn (50 ms of CPU) is over, the run is not
    assert pool.worker_cpu_s() >= before + 0.05  # counted before the run has finished
    done.set()
    future.result()
    pool.executor.shutdown()


def test_usable_cores_follows_a_cgroup_cpu_quota(tmp_path):
    affinity = float(len(os.sched_getaffinity(0)))
    assert usable_cores(tmp_path) == affinity  # no cgroup files: the affinity
    (tmp_path / "cpu.max").write_text("max 100000\n")
    assert usable_cores(tmp_path) == affinity  # v2 without a limit
    (tmp_path / "cpu.max").write_text("50000 100000\n")
    assert usable_cores(tmp_path) == 0.5  # v2: half a core
    (tmp_path / "cpu.max").unlink()
    (tmp_path / "cpu").mkdir()
    (tmp_path / "cpu" / "cpu.cfs_quota_us").write_text("-1\n")
    (tmp_path / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert usable_cores(tmp_path) == affinity  # v1 without a limit
    (tmp_path / "cpu" / "cpu.cfs_quota_us").write_text("25000\n")
    assert usable_cores(tmp_path) == 0.25  # v1: a quarter of a core


def _arrays(agents: int) -> SceneArrays:
    z = np.zeros((agents, 3), np.float32)
    return SceneArrays(
        np.arange(agents),
        z,
        None,
        np.zeros((agents, 10, 2)),
        np.ones((agents, 10), bool),
        np.zeros((0, 10, 2)),
        np.zeros((0, 6)),
    )


def test_split_jobs_respects_both_caps_in_request_order():
    scenes = [_arrays(n) for n in (100, 100, 30, 128, 1, 1, 1)]
    chunks = split_jobs(scenes, BatchLimits(3, 200, 0.0, 64, 1))
    assert [[s.num_agents for s in c] for c in chunks] == [[100, 100], [30, 128, 1], [1, 1]]
    assert [s for c in chunks for s in c] == scenes


def test_split_jobs_keeps_padding_within_the_limit():
    scenes = [_arrays(n) for n in (10, 10, 11, 30, 9, 9, 9, 100)]
    chunks = split_jobs(scenes, BatchLimits(32, 256, 0.0, 64, 1, max_padding=0.1))
    # 10+10+11: 3 x 11 = 33 slots for 31 agents (6 %); +30 would pad 4 x 30 = 120 slots for 61 agents
    assert [[s.num_agents for s in c] for c in chunks] == [[10, 10, 11], [30], [9, 9, 9], [100]]
    assert [s for c in chunks for s in c] == scenes
    assert len(split_jobs(scenes, BatchLimits(32, 256, 0.0, 64, 1))) == 1  # no padding limit: one chunk


def test_no_lock_out_after_a_maximal_request(make_server):
    """One large legal request (split into batches of <= 256 agents), then 1-scene requests with a 1 s deadline
    all succeed at once: the estimate follows each request's own size."""
    srv = make_server(max_batch_agents=256, max_queue_wait_ms=50.0, overload_queue_wait_ms=50.0)
    srv.slow_down("refiner", 0.0, per_slot_s=0.002)  # 2 ms per padded agent slot
    big = pb.RefineRequest(scenes=[synthetic_scene(f"b{i}", agents=128, seed=i) for i in range(4)])
    before = metric("srefiner_batch_agents_count", model="refiner")
    t0 = time.monotonic()
    res = srv.stub.Refine(big, timeout=30)
    assert all(r.status.code == 0 for r in res.results) and time.monotonic() - t0 > 1.0
    assert metric("srefiner_batch_agents_count", model="refiner") == before + 2  # two batches of 256 agents
    small = pb.RefineRequest(scenes=[synthetic_scene("s", agents=8)])
    t1 = time.monotonic()
    for _ in range(5):
        assert srv.stub.Refine(small, timeout=1.0).results[0].status.code == 0
    assert time.monotonic() - t1 < 1.0


def test_open_loop_overload_keeps_goodput_refuses_fast_and_recovers(make_server):
    """2x capacity offered open loop (capacity fixed at ~50 scenes/s: 20 ms batches of one scene)."""
    import asyncio

    from tools.loadtest import build_requests, run_open_loop

    srv = make_server(max_batch_scenes=1, max_queue=64, max_queue_wait_ms=250.0, overload_queue_wait_ms=100.0)
    srv.slow_down("refiner", 0.02)
    requests = build_requests([synthetic_scene(f"o{i}", agents=4, seed=i) for i in range(8)], 1, count=8)
    target = f"127.0.0.1:{srv.port}"
    before = metric("srefiner_rejections_total", reason="overload")
    r = asyncio.run(run_open_loop(target, requests, rate=100.0, duration_s=3.0, timeout_s=0.5, recovery_s=2.0))
    assert metric("srefiner_rejections_total", reason="overload") > before + 50  # sustained overload detected
    capacity = 1 / 0.02
    assert r["goodput_scenes_per_s"] >= 0.8 * capacity * 0.9, str(r)  # 10 % for the fixture model's own time
    assert r["codes"].get("OK", 0) + r["refused_latency_ms"]["n"] >= 0.9 * r["sent"], str(r)  # few client timeouts
    assert r["refused_latency_ms"]["p50"] < 10, str(r)
    # the first ~0.3 s may queue up to the burst limit (250 ms); after that the overload limit holds (100 ms)
    # (with the burst limit alone the queue would stand at ~250 ms and the p50 would exceed 250 ms)
    assert r["ok_latency_ms"]["p50"] < 0.1 * 1e3 + 60, str(r)  # overload limit plus one batch (+ slack)
    assert r["ok_latency_ms"]["p99"] < 0.25 * 1e3 + 100, str(r)  # burst limit plus one batch (+ slack)
    assert r["recovery"]["recovered_after_s"] < 2.0 and r["recovery"]["ok"] > 0, str(r)


def test_a_burst_on_an_idle_server_is_queued_not_shed(make_server):
    """Ten requests at once (~200 ms of work) on a server with spare capacity: all served although the work
    ahead of the last ones exceeds the overload limit (50 ms); the burst limit (400 ms) applies."""
    srv = make_server(max_batch_scenes=1, max_queue_wait_ms=400.0, overload_queue_wait_ms=50.0)
    srv.slow_down("refiner", 0.02)
    req = pb.RefineRequest(scenes=[synthetic_scene("b", agents=3)])
    for _ in range(5):  # the cost model learns ~20 ms per batch (a slow first run of this shape weighs 0.7^4 after 5)
        srv.stub.Refine(req, timeout=10)
    time.sleep(1.1)  # an idle window
    before = [metric("srefiner_rejections_total", reason=r) for r in ("busy", "overload")]
    burst = [srv.stub.Refine.future(req, timeout=10) for _ in range(10)]
    assert all(f.result().results[0].status.code == 0 for f in burst)
    assert [metric("srefiner_rejections_total", reason=r) for r in ("busy", "overload")] == before


def test_busy_server_sheds_before_decoding(make_server):
    srv = make_server(max_queue_wait_ms=50.0, overload_queue_wait_ms=50.0)
    srv.slow_down("refiner", 0.3)
    req = pb.RefineRequest(scenes=[synthetic_scene("w", agents=3)])
    srv.stub.Refine(req, timeout=10)  # the cost model learns ~0.3 s per batch
    gate = srv.hold("refiner")
    before = metric("srefiner_rejections_total", reason="busy")
    first = srv.stub.Refine.future(req, timeout=10)
    _wait_running(srv)
    with pytest.raises(grpc.RpcError) as e:
        srv.stub.Refine(req, timeout=10)
    assert e.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED and "busy" in e.value.details()
    assert not first.done()  # shed while the batch ahead is still held: at once, not after it
    gate.open()
    assert first.result().results[0].status.code == 0
    assert metric("srefiner_rejections_total", reason="busy") == before + 1


def _wait_running(srv, timeout: float = 5.0) -> None:  # noqa: ANN001
    end = time.monotonic() + timeout
    while srv.server.state.refine.ahead_s() <= 0:
        assert time.monotonic() < end
        time.sleep(0.01)
