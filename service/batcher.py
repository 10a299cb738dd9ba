"""Micro-batcher across concurrent requests: caps on scenes and agents, max queue delay, bounded queue,
deadline-aware admission and dequeue, cancelled work dropped. Inference runs on an executor thread.

A request's valid scenes are split into jobs that each fit the batch caps (in request order), so no request
runs a batch larger than `max_scenes` / `max_agents`; scenes share a batch only while padding each of them to
the batch's most agents and most lanes adds at most `max_padding` x the real agent slots and lane slots (on
CPU a padded slot costs as much as a real one: batching scenes of unequal size is slower than running them
one by one). Order of one batch cycle: wait for a queued job -> wait for a free slot -> take the first job ->
take every queued job that fits, waiting at most `max_delay_s` for more only if every worker already had a batch
when it started forming (it could not start sooner anyway; an idle server runs a lone request at once) -> drop
cancelled jobs and jobs whose deadline cannot be met -> hand the batch to the executor -> on the worker, at its
start, drop the jobs cancelled or expired meanwhile (never run) -> run.

The batchers of both models share one `WorkerPool`: its executor, `workers x (1 + PREFETCH_PER_WORKER)` slots
and the registry of handed-over batches (what "every worker already has a batch" and the work ahead count), so
the next batch already waits in the executor's queue when a worker finishes, and starts at once. With one slot
per worker, a finished worker waited for the event loop to release its slot and form and hand over the next
batch: p50 1.9-3.4 ms per batch under load, while other requests' callbacks ran first (session 19,
docs/latency_history.md). A handed-over batch counts as queued (queue limit, queue depth, queue time) until a
worker starts it; its cost is measured from that start. A job that will miss its deadline only because of the
wait for a worker is still run (the worker drops only jobs whose deadline has passed).

Admission (service.cost.CostModel, fitted on the batches actually run): a request is refused with
DEADLINE_EXCEEDED only when work is queued or running ahead of it and that work plus its own estimated cost
exceeds its deadline; on an idle server every request is admitted. At dequeue a job is dropped when its
deadline has passed, or when its own estimated cost exceeds the time left while the cost model is fresh
(measured within `REMEASURE_S`); a stale model is re-measured by running the job, so a wrong estimate can
never lock clients out for longer than that.

Shedding (RESOURCE_EXHAUSTED, before decoding): when the queue is full, or when the work ahead is estimated
longer than `max_wait_s` (reason `busy`), or, under sustained overload, longer than `overload_wait_s` (reason
`overload`). Overload is judged from demand, not from the queue (`service.cost.Demand`, one for the pool):
the work offered in the last 0.25 s, served or not (each request priced at its model's average seconds and CPU
per scene, over the last ~100 batches, plus the CPU a request costs outside the model), over what the workers
and the usable cores can do in that time; sustained overload starts at 1.5x and ends below 1x. At 2x capacity
that is detected after 0.19 s of arrivals, while the queue of a server at half load, which may stand for a
second or more by chance, is not mistaken for it. A burst on a server with spare capacity may queue up to
`max_wait_s` of work and is served if it is less than 1.5 windows of work (a larger one reads as sustained
overload); sustained overload keeps the queue short so admitted latency stays low.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import grpc

from service import metrics as m
from service.codec import SceneArrays
from service.cost import CostModel, Demand, usable_cores
from service.errors import ServiceError

RunFn = Callable[[Sequence[SceneArrays]], list[Any]]
REMEASURE_S = 1.0  # a cost model older than this is not trusted to drop work at dequeue
PREFETCH_PER_WORKER = 1  # batches handed to the executor ahead of the workers, per worker
SCENE_COST_DECAY = 0.99  # per batch: the average cost of a scene follows the mix of scenes, not the last one
THREAD_CLOCKS = hasattr(time, "pthread_getcpuclockid")  # per-thread CPU clocks (Linux); without: no CPU term


@dataclass(frozen=True)
class BatchLimits:
    max_scenes: int
    max_agents: int
    max_delay_s: float
    max_queue: int  # scenes waiting (not yet running)
    workers: int  # batches running at once
    max_wait_s: float = math.inf  # estimated wait for the work ahead beyond which new requests are shed
    overload_wait_s: float = math.inf  # the same limit under sustained overload (<= max_wait_s)
    max_padding: float = math.inf  # padded agent (lane) slots beyond the real ones, as a fraction of those

    def fits(self, size: BatchSize) -> bool:
        """Whether scenes of this total size may form one batch."""
        pad = 1.0 + self.max_padding
        padded_ok = math.isinf(pad) or (
            size.scenes * size.widest <= pad * size.agents and size.scenes * size.most_lanes <= pad * size.lanes
        )
        return size.scenes <= self.max_scenes and size.agents <= self.max_agents and (size.scenes == 1 or padded_ok)


@dataclass(frozen=True)
class BatchSize:
    """Scenes, their agents and lanes in all, and the most agents and lanes of one of them."""

    scenes: int = 0
    agents: int = 0
    lanes: int = 0
    widest: int = 0
    most_lanes: int = 0

    @property
    def slots(self) -> int:
        """Padded agent slots of these scenes run as one batch (B x A_max, what CostModel prices)."""
        return self.scenes * self.widest

    @staticmethod
    def of(scenes: Sequence[SceneArrays]) -> BatchSize:
        a, m = [s.num_agents for s in scenes], [s.num_lanes for s in scenes]
        return BatchSize(len(scenes), sum(a), sum(m), max(a, default=0), max(m, default=0))

    def __add__(self, o: BatchSize) -> BatchSize:
        return BatchSize(
            self.scenes + o.scenes,
            self.agents + o.agents,
            self.lanes + o.lanes,
            max(self.widest, o.widest),
            max(self.most_lanes, o.most_lanes),
        )


@dataclass(eq=False)  # kept in a set, by identity
class _Handed:
    """A batch handed to the executor: whose, its scenes, estimated seconds, and its start once a worker took it."""

    owner: str  # the MicroBatcher's name
    scenes: int
    estimate: float
    started: float | None = None  # time.monotonic(), written once on the worker thread, read on the loop

    def left(self, now: float) -> float:
        started = self.started
        return self.estimate if started is None else max(0.0, self.estimate - (now - started))


class WorkerPool:
    """The inference threads the batchers of every model share, what they have been handed, and the demand on
    them and on the process's cores (loop thread only, except `_Handed.started`)."""

    def __init__(self, executor: Executor, workers: int, cores: float | None = None) -> None:
        self.executor, self.workers = executor, workers
        self.slots = asyncio.Semaphore(workers * (1 + PREFETCH_PER_WORKER))
        self.handed: set[_Handed] = set()  # handed to the executor and not finished (running or next)
        self._clocks: dict[int, int] = {}  # worker thread ident -> its CPU clock (written by the workers)
        cores = (usable_cores() if cores is None else cores) if THREAD_CLOCKS else math.inf
        self.demand = Demand(workers, cores, self.worker_cpu_s)

    def on_worker(self) -> None:
        """Called on a worker thread before each run: its CPU clock joins `worker_cpu_s`."""
        ident = threading.get_ident()
        if THREAD_CLOCKS and ident not in self._clocks:
            self._clocks[ident] = time.pthread_getcpuclockid(ident)

    def worker_cpu_s(self) -> float:
        """CPU seconds the worker threads have used so far (runs in progress included)."""
        total = 0.0
        for clock in list(self._clocks.values()):
            try:
                total += time.clock_gettime(clock)
            except OSError:  # the thread has ended (executor shut down)
                pass
        return total

    def every_worker_busy(self) -> bool:
        return len(self.handed) >= self.workers

    def left_s(self, now: float) -> float:
        """Estimated seconds of work handed over and not finished, all models together (not spread)."""
        return sum(h.left(now) for h in self.handed)

    def of(self, owner: str) -> list[_Handed]:
        return [h for h in self.handed if h.owner == owner]


@dataclass(eq=False)  # compared and hashed by identity
class _Job:
    scenes: Sequence[SceneArrays]
    size: BatchSize
    deadline: float | None  # time.monotonic() seconds
    future: asyncio.Future[list[Any]]
    enqueued: float = field(default_factory=time.monotonic)


def split_jobs(scenes: Sequence[SceneArrays], limits: BatchLimits) -> list[list[SceneArrays]]:
    """Consecutive chunks of `scenes` that each fit `limits` (a scene larger than `max_agents` alone forms a
    chunk: the codec's per-scene agent limit bounds it)."""
    chunks: list[list[SceneArrays]] = []
    size = BatchSize()
    for s in scenes:
        one = BatchSize.of([s])
        if not chunks or not limits.fits(size + one):
            chunks.append([])
            size = BatchSize()
        chunks[-1].append(s)
        size = size + one
    return chunks


class MicroBatcher:
    """Batches jobs for one model pipeline (`name` is the metrics `model` label)."""

    def __init__(self, name: str, run: RunFn, pool: WorkerPool, limits: BatchLimits) -> None:
        self.name = name
        self._run = run
        self._pool = pool
        self._limits = limits
        self._jobs: deque[_Job] = deque()
        self._wakeup = asyncio.Event()
        self._queued_scenes = 0
        self._queued_slots = 0
        self.cost = CostModel()
        self._scene_s = 0.0  # worker seconds per scene, exponential average over the last ~100 batches
        self._measured_at = -math.inf  # time.monotonic() of the last cost measurement
        self._task: asyncio.Task[None] | None = None
        self._tasks: set[asyncio.Task[None]] = set()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._loop(), name=f"batcher-{self.name}")

    async def close(self) -> None:
        if self._task:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def handed(self) -> int:
        """This model's batches handed to the executor and not finished (running or next)."""
        return len(self._pool.of(self.name))

    def ahead_s(self) -> float:
        """Estimated time until work queued or running now has finished (spread over the workers)."""
        now = time.monotonic()
        running = self._pool.left_s(now)  # every model's batches: they share the workers
        # each queued job estimated as its own batch: jobs that do share a batch are cheaper (conservative)
        return (running + self.cost.seconds(self._queued_slots, len(self._jobs))) / self._limits.workers

    def arrive(self, scenes: int) -> None:
        """Count a request's scenes as offered work (the pool's demand), then `check_queue` them (before
        decoding)."""
        self._pool.demand.arrive(time.monotonic(), scenes * self._scene_s)
        self.check_queue(scenes)

    def check_queue(self, extra_scenes: int = 0) -> None:
        """Raise RESOURCE_EXHAUSTED when `extra_scenes` more would overflow the queue, or when the work ahead
        is estimated to take longer than the wait limit (cheap: called before decoding)."""
        queued = self._queued_scenes + sum(h.scenes for h in self._pool.of(self.name) if h.started is None)
        if queued + extra_scenes > self._limits.max_queue:
            raise ServiceError(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"queue full ({queued} scenes queued, limit {self._limits.max_queue}); retry with backoff",
                "queue_full",
            )
        wait, lim = self.ahead_s(), self._limits
        reason = "busy" if wait > lim.max_wait_s else "overload" if wait > lim.overload_wait_s else None
        if reason == "overload" and not self._pool.demand.overloaded(time.monotonic()):
            reason = None
        if reason:
            limit = lim.max_wait_s if reason == "busy" else lim.overload_wait_s
            raise ServiceError(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"{reason}: estimated wait {wait * 1e3:.0f} ms > limit {limit * 1e3:.0f} ms; retry with backoff",
                reason,
            )

    async def submit(self, scenes: Sequence[SceneArrays], timeout_s: float | None) -> list[Any]:
        """Queue the scenes of one request; returns one output per scene or raises ServiceError."""
        self.check_queue(len(scenes))
        lim = self._limits
        chunks = split_jobs(scenes, lim)
        sizes = [BatchSize.of(c) for c in chunks]
        busy = bool(self._jobs or self._pool.handed)
        if timeout_s is not None and busy:
            need = self.ahead_s() + self.cost.seconds(sum(z.slots for z in sizes), len(chunks))
            if timeout_s < need:
                raise ServiceError(
                    grpc.StatusCode.DEADLINE_EXCEEDED,
                    f"deadline {timeout_s * 1e3:.1f} ms < estimated {need * 1e3:.1f} ms (work queued ahead)",
                    "deadline",
                )
        loop = asyncio.get_running_loop()
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        jobs = [_Job(c, z, deadline, loop.create_future()) for c, z in zip(chunks, sizes, strict=True)]
        for job in jobs:
            self._jobs.append(job)
            self._queued_scenes += len(job.scenes)
            self._queued_slots += job.size.slots
            m.QUEUE_DEPTH.inc(len(job.scenes))
        self._wakeup.set()
        # a cancelled RPC cancels these futures; the loop then drops the jobs
        try:
            parts = await asyncio.gather(*(j.future for j in jobs))
        except BaseException:
            for j in jobs:  # one part failed: the rest of the request is not run for nothing
                j.future.cancel()
            raise
        return [out for part in parts for out in part]

    def _pop(self) -> _Job:
        job = self._jobs.popleft()
        self._queued_scenes -= len(job.scenes)
        self._queued_slots -= job.size.slots
        return job  # still in the queue depth gauge until a worker starts its batch (or _admit drops it)

    async def _queued(self) -> None:
        while not self._jobs:
            self._wakeup.clear()
            await self._wakeup.wait()

    async def _next_job(self) -> _Job:
        await self._queued()
        return self._pop()

    async def _collect(self) -> list[_Job]:
        batch = [await self._next_job()]
        try:
            return await self._fill(batch)
        except asyncio.CancelledError:  # closed while forming a batch: its jobs leave the queue depth
            m.QUEUE_DEPTH.dec(sum(len(j.scenes) for j in batch))
            raise

    async def _fill(self, batch: list[_Job]) -> list[_Job]:
        """Add queued jobs that fit to `batch` (in place), waiting for more only while every worker has one."""
        size = sum((j.size for j in batch), BatchSize())
        # wait for company only while every worker already has a batch: this one could not start sooner anyway
        until = time.monotonic() + (self._limits.max_delay_s if self._pool.every_worker_busy() else 0.0)
        while True:
            while self._jobs and self._limits.fits(size + self._jobs[0].size):
                size = size + self._jobs[0].size
                batch.append(self._pop())
            if self._jobs or time.monotonic() >= until:  # full (next job does not fit) or waited enough
                return batch
            self._wakeup.clear()
            try:
                await asyncio.wait_for(self._wakeup.wait(), until - time.monotonic())
            except TimeoutError:
                return batch

    def _admit(self, batch: list[_Job]) -> list[_Job]:
        """Drop cancelled jobs and jobs that can no longer finish before their deadline."""
        now, keep = time.monotonic(), []
        fresh = now - self._measured_at < REMEASURE_S
        for job in batch:
            if job.future.done():  # cancelled RPC (counted by the servicer)
                m.QUEUE_DEPTH.dec(len(job.scenes))
                continue
            left = math.inf if job.deadline is None else job.deadline - now
            need = self.cost.seconds(job.size.slots) if fresh else 0.0
            if left <= 0 or left < need:
                why = (
                    "deadline expired while queued"
                    if left <= 0
                    else (f"{left * 1e3:.1f} ms left < estimated {need * 1e3:.1f} ms")
                )  # counted by the servicer, once per request like every rejection
                m.QUEUE_DEPTH.dec(len(job.scenes))
                job.future.set_exception(_not_run(why))
            else:
                keep.append(job)
        return keep

    async def _loop(self) -> None:
        while True:
            await self._queued()  # before taking a slot: the models share them, an idle one must not hold one
            await self._pool.slots.acquire()
            try:
                batch = self._admit(await self._collect())
            except BaseException:  # closed while forming a batch: the slot goes back to the pool
                self._pool.slots.release()
                raise
            if not batch:
                self._pool.slots.release()
                continue
            slots = sum((j.size for j in batch), BatchSize()).slots
            handed = _Handed(self.name, sum(len(j.scenes) for j in batch), self.cost.seconds(slots))
            self._pool.handed.add(handed)
            task = asyncio.get_running_loop().create_task(self._execute(batch, handed))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

    def _run_on_worker(
        self, batch: list[_Job], handed: _Handed
    ) -> tuple[list[_Job], list[Any], float, Exception | None]:
        """On an executor thread: drop the jobs cancelled or expired since the hand-over, run the rest. Returns
        (the jobs run, their outputs in order, the seconds the run took, the model's exception or None). Reading
        an asyncio future's done() here is a read of its state; the loop re-checks before setting any result."""
        handed.started = now = time.monotonic()
        self._pool.on_worker()
        m.QUEUE_DEPTH.dec(handed.scenes)
        live = [j for j in batch if not j.future.done() and (j.deadline is None or j.deadline > now)]
        if not live:
            return live, [], 0.0, None
        for job in live:
            m.QUEUE_TIME.labels(self.name).observe(now - job.enqueued)
        try:
            outputs = self._run([s for j in live for s in j.scenes])
        except Exception as e:  # noqa: BLE001 - any model failure becomes INTERNAL for the jobs it ran
            return live, [], time.monotonic() - now, e
        return live, outputs, time.monotonic() - now, None

    async def _execute(self, batch: list[_Job], handed: _Handed) -> None:
        try:
            try:
                live, outputs, took, error = await asyncio.get_running_loop().run_in_executor(
                    self._pool.executor, self._run_on_worker, batch, handed
                )
            except Exception as e:  # noqa: BLE001 - the executor refused or failed it (e.g. shut down): INTERNAL
                live, outputs, took, error = batch, [], 0.0, e
            self._deliver(batch, live, outputs, took, error)
        finally:
            self._pool.handed.discard(handed)
            if handed.started is None:  # never started (the executor shut down first): no longer queued
                m.QUEUE_DEPTH.dec(handed.scenes)
            self._pool.slots.release()

    def _deliver(
        self, batch: list[_Job], live: list[_Job], outputs: list[Any], took: float, error: Exception | None
    ) -> None:
        """Answer every job of `batch` not answered yet: the ones the worker dropped DEADLINE_EXCEEDED, the ones
        it ran their outputs, or INTERNAL if the model failed."""
        ran = set(live)  # jobs are hashed by identity
        self._pool.demand.ran(took)
        for job in batch:  # expired while handed over (counted by the servicer)
            if job not in ran and not job.future.done():
                job.future.set_exception(_not_run("deadline expired while queued"))
        if error is not None:
            err = ServiceError(grpc.StatusCode.INTERNAL, f"{self.name} inference failed: {error}")
            for job in live:
                if not job.future.done():
                    job.future.set_exception(err)
            return
        if live:
            self._measured(sum((j.size for j in live), BatchSize()).slots, sum(len(j.scenes) for j in live), took)
        i = 0
        for job in live:
            if not job.future.done():
                job.future.set_result(outputs[i : i + len(job.scenes)])
            i += len(job.scenes)

    def _measured(self, slots: int, scenes: int, seconds: float) -> None:
        self._measured_at = time.monotonic()
        self.cost.observe(slots, seconds)
        keep = SCENE_COST_DECAY if self._scene_s else 0.0
        self._scene_s = keep * self._scene_s + (1.0 - keep) * seconds / scenes


def _not_run(why: str) -> ServiceError:
    return ServiceError(grpc.StatusCode.DEADLINE_EXCEEDED, f"{why}; not run", "deadline")
