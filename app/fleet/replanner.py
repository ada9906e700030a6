"""When the fleet service re-plans between requests: :func:`app.fleet.allocation.replan`
on the :mod:`~app.fleet.mirror` of the robots' plans, with the online benchmark's triggers.

As :class:`app.bench.fleet_policies.AbbraFleetPolicy` does in ``abbra bench fleet
--reading online``: after accepted requests (a single POST, or a batch once the dispatcher
has awarded its tasks; ``batch`` = how many) the full step with :data:`ONLINE`; when a robot
comes free (one of its tasks ended) while a task waits (a queued task predicted to miss),
the retry step (no rebalance, ``ONLINE.retry_iterations`` re-auctions). The mirror is taken
once the heartbeats agree with the ledger (the new tasks acknowledged and listed), or after
:data:`WAIT_S` with the robots that agree.

The step runs in a worker process (one, started at the first re-plan, ``spawn``: no fork of
a threaded service): on the benchmark's Solomon-100 online runs it re-plans at most 75 open
tasks at a time, in 8 ms CPU median, 46 ms p99, 91 ms at most, and on a thread of this
process those ms would hold the GIL from the event loop (measured: 77 ms of loop lag during
a 170 ms step). Its cost grows fast with route length (rebalance: 0.17 s for 4 robots of
25 stops, 3.8 s for 3 of 110), so a mirror of more than :data:`MAX_OPEN` open tasks is not
re-planned (``skipped``; the dispatcher's single-task re-auctions go on).
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import multiprocessing.connection
import os
import threading
import time
from collections import deque
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from datetime import datetime

from app.fleet.allocation import ONLINE, Replan
from app.fleet.mirror import Mirror, Move, mirror
from app.fleet.records import FleetTask
from app.fleet.robots import RobotEntry

log = logging.getLogger("abbra.fleet.replanner")

WAIT_S = 1.0
"""How long a re-plan waits for heartbeats to catch up with the ledger."""
STALE_S = 0.75
"""A robot whose last heartbeat is older than this (three periods) is left out: it may be gone."""
MAX_OPEN = 80
"""Open tasks (planned and waiting) a re-plan takes on at most (the benchmark's: <= 75)."""


@dataclass(frozen=True, slots=True)
class Job:
    mirror: Mirror
    settings: Replan
    batch: int
    seed: int


class Replanner:
    def __init__(
        self, settings: Replan = ONLINE, wait_s: float = WAIT_S, max_open: int = MAX_OPEN
    ) -> None:
        self.settings = settings
        self.wait_s = wait_s
        self.max_open = max_open
        self.requests = 0
        """Accepted requests since the last re-plan."""
        self.freed = False
        """A robot came free since the last re-plan."""
        self.since: float | None = None
        self.runs = 0
        self.skipped = 0
        """Re-plans not made: more than ``max_open`` open tasks."""
        self.moved = 0
        self.dropped = 0
        """Re-plans computed but not carried out: an award overtook their mirror."""
        self.cpu_ms: deque[float] = deque(maxlen=10_000)
        """CPU time of each step (in the worker), ms."""
        self._worker: ProcessPoolExecutor | None = None

    def requested(self, n: int, mono: float) -> None:
        if n:
            self.requests += n
            self.since = mono if self.since is None else self.since

    def came_free(self, mono: float) -> None:
        self.freed = True
        self.since = mono if self.since is None else self.since

    def job(
        self,
        robots: Iterable[RobotEntry],
        tasks: Iterable[FleetTask],
        now: datetime,
        mono: float,
    ) -> Job | None:
        """The re-plan due now (``None``: nothing to do, or wait for the heartbeats)."""
        if not self.requests and not self.freed:
            return None
        tasks = list(tasks)
        m = mirror([e for e in robots if mono - e.seen_mono <= STALE_S], tasks, now)
        awaiting = any(t.robot is None and not t.pinned and not t.finished for t in tasks)
        patient = self.since is not None and mono - self.since < self.wait_s
        if (patient and (awaiting or m.in_flight)) or not m.plans:
            return None  # (no robot to re-plan yet: what is pending stays pending)
        batch, settings = self.requests, self.settings
        if not batch:
            if not m.unplaced or not settings.retry_iterations:
                self.freed, self.since = False, None
                return None
            settings = replace(settings, exchange=False, iterations=settings.retry_iterations)
        self.requests, self.freed, self.since = 0, False, None
        if len(m.unplaced) + sum(len(p.stops) for p in m.plans.values()) > self.max_open:
            self.skipped += 1
            return None
        self.runs += 1
        return Job(m, settings, batch, self.runs)

    async def run(self, job: Job) -> list[Move]:
        """The job's moves, computed in the worker process (none if it failed)."""
        if self._worker is None:
            spawn = multiprocessing.get_context("spawn")
            self._worker = ProcessPoolExecutor(1, spawn, initializer=_end_with_parent)
        try:
            moves, ms = await asyncio.get_running_loop().run_in_executor(self._worker, _work, job)
        except Exception:  # a broken worker: a new one next time
            log.exception("fleet: re-plan failed")
            self.close()
            return []
        self.cpu_ms.append(ms)
        return moves

    def close(self) -> None:
        if self._worker is not None:
            self._worker.shutdown(wait=False, cancel_futures=True)
            self._worker = None

    def again(self, job: Job, mono: float) -> None:
        """An award overtook the job's mirror: do it again on the next one."""
        self.dropped += 1
        self.requests += job.batch
        self.came_free(mono)


def _work(job: Job) -> tuple[list[Move], float]:
    """In the worker: the job's moves and the CPU ms they took."""
    c0 = time.process_time()
    moves = job.mirror.replan(job.batch, job.settings, job.seed)
    return moves, (time.process_time() - c0) * 1e3


def _end_with_parent() -> None:
    """In the worker: exit as soon as the fleet service's process is gone (even by kill -9:
    a pool's worker holds its own queue's pipe open, so it would never see an end-of-file)."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(0)

    threading.Thread(target=watch, name="end-with-parent", daemon=True).start()
