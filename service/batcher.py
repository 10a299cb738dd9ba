"""Micro-batcher across concurrent requests: caps on scenes and agents, max queue delay, bounded queue,
deadline-aware admission and dequeue, cancelled work dropped. Inference runs on an executor thread.

A request's valid scenes are split into jobs that each fit the batch caps (in request order), so no request
runs a batch larger than `max_scenes` / `max_agents`. Order of one batch cycle: wait for a free inference
slot -> take the first job -> take every queued job that fits the caps, waiting at most `max_delay_s` for
more -> drop cancelled jobs and jobs whose deadline cannot be met -> run.

Admission (service.cost.CostModel, fitted on the batches actually run): a request is refused with
DEADLINE_EXCEEDED only when work is queued or running ahead of it and that work plus its own estimated cost
exceeds its deadline; on an idle server every request is admitted. At dequeue a job is dropped when its
deadline has passed, or when its own estimated cost exceeds the time left while the cost model is fresh
(measured within `REMEASURE_S`); a stale model is re-measured by running the job, so a wrong estimate can
never lock clients out for longer than that.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import grpc

from service import metrics as m
from service.codec import SceneArrays
from service.cost import CostModel
from service.errors import ServiceError

RunFn = Callable[[Sequence[SceneArrays]], list[Any]]
REMEASURE_S = 1.0  # a cost model older than this is not trusted to drop work at dequeue


@dataclass(frozen=True)
class BatchLimits:
    max_scenes: int
    max_agents: int
    max_delay_s: float
    max_queue: int  # scenes waiting (not yet running)
    workers: int  # batches running at once
    max_wait_s: float = math.inf  # estimated wait for the work ahead beyond which new requests are shed


@dataclass
class _Job:
    scenes: Sequence[SceneArrays]
    agents: int
    slots: int  # padded agent slots if run alone
    deadline: float | None  # time.monotonic() seconds
    future: asyncio.Future[list[Any]]
    enqueued: float = field(default_factory=time.monotonic)


def split_jobs(scenes: Sequence[SceneArrays], max_scenes: int, max_agents: int) -> list[list[SceneArrays]]:
    """Consecutive chunks of `scenes` with at most `max_scenes` scenes and `max_agents` agents each (a scene
    larger than `max_agents` alone forms a chunk: the codec's per-scene agent limit bounds it)."""
    chunks: list[list[SceneArrays]] = []
    agents = 0
    for s in scenes:
        if not chunks or len(chunks[-1]) >= max_scenes or agents + s.num_agents > max_agents:
            chunks.append([])
            agents = 0
        chunks[-1].append(s)
        agents += s.num_agents
    return chunks


class MicroBatcher:
    """Batches jobs for one model pipeline (`name` is the metrics `model` label)."""

    def __init__(self, name: str, run: RunFn, executor: Executor, limits: BatchLimits) -> None:
        self.name = name
        self._run = run
        self._executor = executor
        self._limits = limits
        self._jobs: deque[_Job] = deque()
        self._wakeup = asyncio.Event()
        self._slots = asyncio.Semaphore(limits.workers)
        self._queued_scenes = 0
        self._queued_slots = 0
        self._running: dict[int, tuple[float, float]] = {}  # batch id -> (start, estimated seconds)
        self.cost = CostModel()
        self._measured_at = -math.inf  # time.monotonic() of the last cost measurement
        self._task: asyncio.Task[None] | None = None
        self._tasks: set[asyncio.Task[None]] = set()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._loop(), name=f"batcher-{self.name}")

    async def close(self) -> None:
        if self._task:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def ahead_s(self) -> float:
        """Estimated time until work queued or running now has finished (spread over the workers)."""
        now = time.monotonic()
        running = sum(max(0.0, est - (now - start)) for start, est in self._running.values())
        lim = self._limits
        batches = max(-(-self._queued_scenes // lim.max_scenes), -(-self._queued_slots // lim.max_agents))
        return (running + self.cost.seconds(self._queued_slots, batches)) / lim.workers

    def check_queue(self, extra_scenes: int = 0) -> None:
        """Raise RESOURCE_EXHAUSTED when `extra_scenes` more would overflow the queue, or when the work ahead
        is estimated to take longer than `max_wait_s` (cheap: called before decoding)."""
        if self._queued_scenes + extra_scenes > self._limits.max_queue:
            raise ServiceError(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"queue full ({self._queued_scenes} scenes queued, limit "
                f"{self._limits.max_queue}); retry with backoff",
                "queue_full",
            )
        wait = self.ahead_s()
        if wait > self._limits.max_wait_s:
            raise ServiceError(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"busy: estimated wait {wait * 1e3:.0f} ms > limit {self._limits.max_wait_s * 1e3:.0f} ms; "
                "retry with backoff",
                "busy",
            )

    async def submit(self, scenes: Sequence[SceneArrays], timeout_s: float | None) -> list[Any]:
        """Queue the scenes of one request; returns one output per scene or raises ServiceError."""
        self.check_queue(len(scenes))
        lim = self._limits
        chunks = split_jobs(scenes, lim.max_scenes, lim.max_agents)
        slots = [CostModel.slots([s.num_agents for s in c]) for c in chunks]
        busy = bool(self._jobs or self._running)
        if timeout_s is not None and busy:
            need = self.ahead_s() + self.cost.seconds(sum(slots), len(chunks))
            if timeout_s < need:
                raise ServiceError(
                    grpc.StatusCode.DEADLINE_EXCEEDED,
                    f"deadline {timeout_s * 1e3:.1f} ms < estimated {need * 1e3:.1f} ms (work queued ahead)",
                    "deadline",
                )
        loop = asyncio.get_running_loop()
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        jobs = [
            _Job(c, sum(s.num_agents for s in c), n, deadline, loop.create_future())
            for c, n in zip(chunks, slots, strict=True)
        ]
        for job in jobs:
            self._jobs.append(job)
            self._queued_scenes += len(job.scenes)
            self._queued_slots += job.slots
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
        self._queued_slots -= job.slots
        m.QUEUE_DEPTH.dec(len(job.scenes))
        return job

    async def _next_job(self) -> _Job:
        while not self._jobs:
            self._wakeup.clear()
            await self._wakeup.wait()
        return self._pop()

    def _fits(self, batch: list[_Job], job: _Job) -> bool:
        scenes = sum(len(j.scenes) for j in batch) + len(job.scenes)
        agents = sum(j.agents for j in batch) + job.agents
        return scenes <= self._limits.max_scenes and agents <= self._limits.max_agents

    async def _collect(self) -> list[_Job]:
        batch = [await self._next_job()]
        until = time.monotonic() + self._limits.max_delay_s
        while True:
            while self._jobs and self._fits(batch, self._jobs[0]):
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
                continue
            left = math.inf if job.deadline is None else job.deadline - now
            need = self.cost.seconds(job.slots) if fresh else 0.0
            if left <= 0 or left < need:
                m.REJECTIONS.labels("deadline").inc()
                why = "deadline expired while queued" if left <= 0 else (
                    f"{left * 1e3:.1f} ms left < estimated {need * 1e3:.1f} ms"
                )
                job.future.set_exception(ServiceError(grpc.StatusCode.DEADLINE_EXCEEDED, f"{why}; not run"))
            else:
                m.QUEUE_TIME.labels(self.name).observe(now - job.enqueued)
                keep.append(job)
        return keep

    async def _loop(self) -> None:
        while True:
            await self._slots.acquire()
            batch = self._admit(await self._collect())
            if not batch:
                self._slots.release()
                continue
            slots = CostModel.slots([s.num_agents for j in batch for s in j.scenes])
            key = id(batch)
            self._running[key] = (time.monotonic(), self.cost.seconds(slots))
            task = asyncio.get_running_loop().create_task(self._execute(batch, slots, key))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

    async def _execute(self, batch: list[_Job], slots: int, key: int) -> None:
        scenes = [s for j in batch for s in j.scenes]
        t0 = time.monotonic()
        try:
            outputs = await asyncio.get_running_loop().run_in_executor(self._executor, self._run, scenes)
        except Exception as e:  # noqa: BLE001 - any model failure becomes INTERNAL for the batch
            err = ServiceError(grpc.StatusCode.INTERNAL, f"{self.name} inference failed: {e}")
            for job in batch:
                if not job.future.done():
                    job.future.set_exception(err)
        else:
            self._measured_at = time.monotonic()
            self.cost.observe(slots, self._measured_at - t0)
            i = 0
            for job in batch:
                if not job.future.done():
                    job.future.set_result(outputs[i : i + len(job.scenes)])
                i += len(job.scenes)
        finally:
            del self._running[key]
            self._slots.release()
