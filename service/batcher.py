"""Micro-batcher across concurrent requests: caps on scenes and agents, max queue delay, bounded queue,
deadline-aware admission and dequeue, cancelled work dropped. Inference runs on an executor thread.

A job is all the valid scenes of one request (never split). Order of one batch cycle:
wait for a free inference slot -> take the first job -> take every queued job that fits the caps, waiting
at most `max_delay_s` for more -> drop cancelled jobs and jobs whose deadline cannot be met -> run.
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
from service.errors import ServiceError

RunFn = Callable[[Sequence[SceneArrays]], list[Any]]


@dataclass(frozen=True)
class BatchLimits:
    max_scenes: int
    max_agents: int
    max_delay_s: float
    max_queue: int  # scenes waiting (not yet running)
    workers: int  # batches running at once


@dataclass
class _Job:
    scenes: Sequence[SceneArrays]
    agents: int
    deadline: float | None  # time.monotonic() seconds
    future: asyncio.Future[list[Any]]
    enqueued: float = field(default_factory=time.monotonic)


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
        self._running = 0
        self._unfinished = 0  # admitted jobs whose future is not done yet
        self._admitting = True
        self._idle = asyncio.Event()
        self._idle.set()
        self._batch_s = 0.0  # EWMA of one batch's inference time, for deadline estimates
        self._task: asyncio.Task[None] | None = None
        self._tasks: set[asyncio.Task[None]] = set()

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._loop(), name=f"batcher-{self.name}")

    def stop_admitting(self) -> None:
        self._admitting = False

    async def drain(self) -> None:
        """Wait until every admitted job has finished (queued and running)."""
        await self._idle.wait()

    async def close(self) -> None:
        if self._task:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    def estimate_s(self) -> float:
        """Time a new job would take to finish: the batches ahead of it plus its own."""
        ahead = math.ceil(self._queued_scenes / self._limits.max_scenes) + self._running
        return (ahead + 1) * self._batch_s

    async def submit(self, scenes: Sequence[SceneArrays], timeout_s: float | None) -> list[Any]:
        """Queue the scenes of one request; returns one output per scene or raises ServiceError."""
        if not self._admitting:
            raise ServiceError(grpc.StatusCode.UNAVAILABLE, "server is draining")
        if self._queued_scenes + len(scenes) > self._limits.max_queue:
            raise ServiceError(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"queue full ({self._queued_scenes} scenes queued, limit "
                f"{self._limits.max_queue}); retry with backoff",
                "queue_full",
            )
        if timeout_s is not None and timeout_s < self.estimate_s():
            raise ServiceError(
                grpc.StatusCode.DEADLINE_EXCEEDED,
                f"deadline {timeout_s * 1e3:.1f} ms < estimated {self.estimate_s() * 1e3:.1f} ms",
                "deadline",
            )
        now = time.monotonic()
        job = _Job(
            scenes,
            sum(s.num_agents for s in scenes),
            None if timeout_s is None else now + timeout_s,
            asyncio.get_running_loop().create_future(),
        )
        self._jobs.append(job)
        self._queued_scenes += len(scenes)
        m.QUEUE_DEPTH.inc(len(scenes))
        self._unfinished += 1
        self._idle.clear()
        job.future.add_done_callback(self._job_done)
        self._wakeup.set()
        return await job.future  # a cancelled RPC cancels this future; the loop then drops the job

    def _pop(self) -> _Job:
        job = self._jobs.popleft()
        self._queued_scenes -= len(job.scenes)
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
        for job in batch:
            if job.future.done():  # cancelled RPC (counted by the servicer)
                continue
            if job.deadline is not None and job.deadline < now + self._batch_s:
                m.REJECTIONS.labels("deadline").inc()
                job.future.set_exception(
                    ServiceError(
                        grpc.StatusCode.DEADLINE_EXCEEDED, "deadline expired while queued; not run", None
                    )
                )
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
            self._running += 1
            task = asyncio.get_running_loop().create_task(self._execute(batch))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)

    async def _execute(self, batch: list[_Job]) -> None:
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
            self._batch_s = (
                0.8 * self._batch_s + 0.2 * (time.monotonic() - t0)
                if self._batch_s
                else (time.monotonic() - t0)
            )
            i = 0
            for job in batch:
                if not job.future.done():
                    job.future.set_result(outputs[i : i + len(job.scenes)])
                i += len(job.scenes)
        finally:
            self._running -= 1
            self._slots.release()

    def _job_done(self, _future: asyncio.Future[list[Any]]) -> None:
        self._unfinished -= 1
        if self._unfinished == 0:
            self._idle.set()
