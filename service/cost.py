"""Cost models for admission: what one batch costs (`CostModel`) and how much work is offered (`Demand`).

`CostModel`: seconds per padded agent slot, learnt online per batch size.

A batch of B scenes padded to A agents has B x A agent slots. Its cost is not linear in the slots (fixed
overhead dominates small batches, agent-agent attention grows faster than linearly in large ones), so the
model keeps one exponentially weighted average of seconds-per-slot for each power-of-two size class and
estimates a batch from its own class, or, where that class was never measured, from the nearest measured one
(proportionally). Every executed batch updates its class, so the estimate follows what the server measures
now, and one huge batch cannot pin the estimate of small requests: they are judged by their own class as
soon as one of them has run. Before any measurement the model estimates 0 s (admission then admits).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

CLASSES = 16  # size classes 1, 2-3, 4-7, ..., >= 2**15 slots


class CostModel:
    """Online estimate of one batch's seconds from its padded agent slots (B x A_max)."""

    def __init__(self, decay: float = 0.7) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"decay must be in (0, 1), got {decay}")
        self.decay = decay
        self._per_slot: list[float | None] = [None] * CLASSES

    @staticmethod
    def size_class(slots: int) -> int:
        return min(CLASSES - 1, max(1, slots).bit_length() - 1)

    def observe(self, slots: int, seconds: float) -> None:
        c = self.size_class(slots)
        rate = seconds / max(1, slots)
        old = self._per_slot[c]
        self._per_slot[c] = rate if old is None else self.decay * old + (1.0 - self.decay) * rate

    def per_slot(self, slots: int) -> float:
        """Seconds per slot for a batch of this size: its own class, else the nearest measured class."""
        c = self.size_class(slots)
        measured = [(abs(i - c), i) for i, r in enumerate(self._per_slot) if r is not None]
        if not measured:
            return 0.0
        return float(self._per_slot[min(measured)[1]])  # type: ignore[arg-type]

    def seconds(self, slots: int, batches: int = 1) -> float:
        """Estimated time of `batches` equal batches holding `slots` padded agent slots in all."""
        if slots <= 0 or batches <= 0:
            return 0.0
        return self.per_slot(max(1, slots // batches)) * slots


DEMAND_WINDOW_S = 0.25  # arrivals counted over this window to measure demand
OVERLOAD_DEMAND = 1.5  # demand (x capacity) that starts sustained overload
RELEASE_DEMAND = 1.0  # demand below which sustained overload ends
CPU_SAMPLE_S = 0.02  # the CPU clocks are read at most this often (read at every request they cost throughput)


class Demand:
    """Work offered in the last `window_s` (served or not) as a multiple of what the server can do in that time.

    Two resources bound a server and every model shares both: the inference workers (model wall seconds, over
    `workers` x window) and the CPU the process may use (model CPU seconds plus the CPU a request costs outside
    the model: gRPC, the event loop, decoding, encoding; over `cores` x window). Demand is the larger ratio; as
    a request's CPU outside the model (~1 ms) exceeds what a worker waits within a run, the CPU term usually
    binds, also with as many workers as cores. Pricing scenes by the workers' time alone read 2x capacity as
    ~1.5x on one core shared by the event loop and a worker (session 19's re-run, README "Reliability").

    Arrivals are priced when they arrive: a request's model wall seconds (the callers' current average per
    scene), times the model's CPU per wall second, plus the CPU per request outside the model. Both rates come
    from the CPU clocks, read at most every `CPU_SAMPLE_S` and compared over the last window: the process's CPU
    time (`cpu_clock`) minus the model threads' (`model_cpu`, read live) per request, and the model threads' CPU
    over the wall time of the runs that finished (`ran`). That split is exact with one intra-op thread per
    worker (the default); with more, the other onnxruntime threads' CPU counts as per-request cost, which
    refused requests then dilute. Sustained overload starts when demand reaches `start` and ends when it falls
    below `release` (hysteresis, updated at every arrival and check).

    Loop thread only (like the batchers that call it).
    """

    def __init__(
        self,
        workers: int,
        cores: float,
        model_cpu: Callable[[], float],  # CPU seconds the model's threads used so far
        window_s: float = DEMAND_WINDOW_S,
        start: float = OVERLOAD_DEMAND,
        release: float = RELEASE_DEMAND,
        cpu_clock: Callable[[], float] = time.process_time,  # the process's CPU seconds, all threads
        sample_s: float = CPU_SAMPLE_S,
    ) -> None:
        if workers < 1 or cores <= 0 or window_s <= 0 or not 0 < release <= start or not 0 <= sample_s < window_s:
            raise ValueError(f"bad demand settings: {workers=} {cores=} {window_s=} {start=} {release=} {sample_s=}")
        self.workers, self.cores, self.window_s, self.start, self.release = workers, cores, window_s, start, release
        self._model_cpu, self._cpu_clock, self._sample_s = model_cpu, cpu_clock, sample_s
        self._arrivals: deque[tuple[float, float, float]] = deque()  # (time.monotonic(), worker s, CPU s)
        self._worker_s = self._cpu_s = 0.0  # sums over _arrivals
        self._requests = 0
        self._ran_s = 0.0  # wall seconds of every finished model run
        self._marks: deque[tuple[float, float, float, float, int]] = deque()  # (t, process, model CPU, ran, requests)
        self.overhead_s = 0.0  # CPU seconds per request outside the model (last window's measurement)
        self.cpu_per_wall = 1.0  # model CPU seconds per wall second of a run (1 until measured: the upper bound)
        self._overloaded = False

    def ran(self, wall_s: float) -> None:
        """A model run finished after `wall_s` seconds."""
        self._ran_s += wall_s

    def arrive(self, now: float, worker_s: float) -> None:
        """One request arrived at `now` (time.monotonic()) whose scenes need `worker_s` of a worker's time (0
        before anything was measured); updates the overload state."""
        self._requests += 1
        if not self._marks or now - self._marks[-1][0] >= self._sample_s:
            self._sample(now)
        cpu_s = worker_s * self.cpu_per_wall + (self.overhead_s if worker_s > 0 else 0.0)  # nothing measured: 0
        self._arrivals.append((now, worker_s, cpu_s))
        self._worker_s += worker_s
        self._cpu_s += cpu_s
        self.overloaded(now)

    def overloaded(self, now: float) -> bool:
        """Whether the server is in sustained overload at `now` (the hysteresis state, updated)."""
        d = self.ratio(now)
        if d >= self.start:
            self._overloaded = True
        elif d < self.release:
            self._overloaded = False
        return self._overloaded

    def ratio(self, now: float) -> float:
        """Offered work over the last window as a multiple of capacity (the more loaded resource)."""
        lo = now - self.window_s
        while self._arrivals and self._arrivals[0][0] < lo:
            _, w, c = self._arrivals.popleft()
            self._worker_s -= w
            self._cpu_s -= c
        if not self._arrivals:
            self._worker_s = self._cpu_s = 0.0  # no drift from the running sums
        return max(self._worker_s / self.workers, self._cpu_s / self.cores) / self.window_s

    def _sample(self, now: float) -> None:
        """Read the clocks and update both rates over the last window; kept as they were after an idle window
        (the background CPU of an idle server is not a request's cost)."""
        self._marks.append((now, self._cpu_clock(), self._model_cpu(), self._ran_s, self._requests))
        while self._marks[0][0] < now - self.window_s:
            self._marks.popleft()
        t0, p0, c0, r0, n0 = self._marks[0]
        if len(self._marks) > 1 and now - t0 >= self.window_s / 2:
            _, p1, c1, r1, n1 = self._marks[-1]
            self.overhead_s = max(0.0, ((p1 - p0) - (c1 - c0)) / (n1 - n0))
            if r1 > r0:
                self.cpu_per_wall = min(1.0, max(0.0, (c1 - c0) / (r1 - r0)))


def usable_cores(cgroup: Path = Path("/sys/fs/cgroup")) -> float:
    """CPUs this process may use: its CPU affinity, capped by a cgroup CPU quota (v2 `cpu.max`, v1
    `cpu/cpu.cfs_quota_us` over `cpu.cfs_period_us`; a container's CPU limit)."""
    affinity = getattr(os, "sched_getaffinity", None)  # Linux; elsewhere every core
    cores = float(len(affinity(0)) if affinity else os.cpu_count() or 1)
    for quota, period in _cgroup_quota(cgroup):
        if quota > 0 and period > 0:
            cores = min(cores, quota / period)
    return cores


def _cgroup_quota(cgroup: Path) -> list[tuple[float, float]]:
    found = []
    try:
        q, p = (cgroup / "cpu.max").read_text().split()[:2]
        if q != "max":
            found.append((float(q), float(p)))
    except (OSError, ValueError):
        pass
    try:
        q = (cgroup / "cpu" / "cpu.cfs_quota_us").read_text().strip()
        p = (cgroup / "cpu" / "cpu.cfs_period_us").read_text().strip()
        found.append((float(q), float(p)))  # -1: no quota (skipped by the caller)
    except (OSError, ValueError):
        pass
    return found
