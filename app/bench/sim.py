"""Run one TSPTW instance as a stream of visit tasks for one robot, in continuous time.

Each customer node is a visit task. The two readings of the instance (``offline``: every
task requested at 0, deadline = latest time; ``online``: requested at its earliest time,
deadline = latest time) only change the request times.

The simulation jumps from event to event; between events the robot travels along one
segment of the metric graph (:mod:`app.bench.graph`). A *decision cycle* (one auction, for
the auction policies) happens whenever the robot reaches a node and whenever new requests
arrive, so the robot may turn around part-way along a segment. Each cycle:

1. tasks whose request time has come become pending;
2. a pending task that can no longer be reached by its deadline is dropped: it counts as
   missed and the robot does not go there (policies that drop by themselves, such as the
   arbiter's drop policy, do it inside their decision; the runner checks afterwards);
3. the policy picks the node to head for (its wall-clock time is the decision time; its
   CPU time is recorded too, since wall time on a busy machine includes waiting for a core);
4. the robot travels until it reaches the next segment end or the next request arrives.

A task completes on arrival at its node (service time is in the matrix). Travel is the
time spent moving; it stops at the last completion (no return to the depot; the closed-tour
figure is reported too, as ``travel_closed``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np
import numpy.typing as npt

from app.bench.graph import Position, head_for, step_towards
from app.bench.instances import FloatArray, Instance

IntArray = npt.NDArray[np.int64]

#: Arrival within this of the deadline still counts as on time (float noise).
EPS = 1e-9


class Reading(StrEnum):
    """How an instance's time windows become task requests."""

    OFFLINE = "offline"
    """Every task is requested at 0; deadline = latest time (earliest times ignored)."""
    ONLINE = "online"
    """Each task is requested at its earliest time; deadline = latest time."""


@dataclass(frozen=True, slots=True)
class View:
    """What a policy sees at one decision cycle (read-only; arrays are not to be mutated)."""

    now: float
    position: Position
    times: FloatArray
    """Travel time from the robot to every node (turning around where shorter)."""
    pending: IntArray
    """Nodes of the requested tasks that are neither done nor dropped, ascending."""
    deadline: FloatArray
    """Per node: the deadline (latest time); node 0 (the depot) has none that matters."""
    requested: FloatArray
    """Per node: the request time."""
    matrix: FloatArray
    done: npt.NDArray[np.bool_]
    """Per node: visited (completed) already."""
    new_requests: bool
    """Whether tasks were requested since the previous cycle (always true on the first)."""


@dataclass(frozen=True, slots=True)
class Decision:
    target: int | None
    """Node to head for, or ``None`` to stay (idle until the next request)."""
    dropped: tuple[int, ...] = ()
    """Pending tasks the policy itself dropped this cycle (they count as missed)."""


class Policy(Protocol):
    """A decision rule; a fresh one is made for every instance run."""

    name: str
    drops_itself: bool
    """True when the policy applies the drop rule itself (the runner only double-checks)."""

    def decide(self, view: View) -> Decision: ...


@dataclass
class InstanceResult:
    name: str
    tasks: int
    missed: int
    travel: float
    travel_closed: float
    lateness_total: float
    lateness_max: float
    decision_ms: list[float] = field(default_factory=list)
    """Wall-clock time of each decision cycle."""
    decision_cpu_ms: list[float] = field(default_factory=list)
    """CPU time of the same cycles (this thread): robust to a busy, shared machine."""
    order: list[int] = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)
    late: list[int] = field(default_factory=list)
    end_t: float = 0.0
    best_known: float | None = None
    meta: dict[str, float] = field(default_factory=dict)

    @property
    def decision_ms_median(self) -> float:
        return float(np.median(self.decision_ms)) if self.decision_ms else 0.0

    @property
    def decision_ms_max(self) -> float:
        return max(self.decision_ms, default=0.0)

    @property
    def travel_ratio(self) -> float | None:
        if self.best_known is None or self.best_known <= 0:
            return None
        return self.travel / self.best_known

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "tasks": self.tasks,
            "missed": self.missed,
            "travel": round(self.travel, 6),
            "best_known": self.best_known,
            "travel_ratio": None if self.travel_ratio is None else round(self.travel_ratio, 6),
            "travel_closed": round(self.travel_closed, 6),
            "lateness_total": round(self.lateness_total, 6),
            "lateness_max": round(self.lateness_max, 6),
            "late": len(self.late),
            "cycles": len(self.decision_ms),
            "decision_ms_median": round(self.decision_ms_median, 4),
            "decision_ms_max": round(self.decision_ms_max, 4),
            "decision_cpu_ms_median": round(float(np.median(self.decision_cpu_ms)), 4)
            if self.decision_cpu_ms
            else 0.0,
            "decision_cpu_ms_max": round(max(self.decision_cpu_ms, default=0.0), 4),
            "end_t": round(self.end_t, 6),
            "order": self.order,
            "dropped": self.dropped,
        }


_FUTURE, _PENDING, _DONE, _MISSED = 0, 1, 2, 3


def request_times(instance: Instance, reading: Reading) -> FloatArray:
    if reading is Reading.OFFLINE:
        return np.zeros(instance.n_nodes)
    return instance.earliest.astype(np.float64).copy()


def simulate(instance: Instance, policy: Policy, reading: Reading | str) -> InstanceResult:
    """Run ``policy`` on ``instance`` until no task is left (or none can be reached)."""
    reading = Reading(reading)
    m = instance.matrix
    n = instance.n_nodes
    requested = request_times(instance, reading)
    deadline = instance.latest.astype(np.float64)
    status = np.full(n, _FUTURE, dtype=np.int8)
    status[0] = _DONE  # the depot is not a task
    done = np.zeros(n, dtype=bool)
    done[0] = True
    future = sorted(range(1, n), key=lambda i: (requested[i], i))
    fi = 0
    now = 0.0
    pos = Position.at(0)
    res = InstanceResult(instance.name, n - 1, 0, 0.0, 0.0, 0.0, 0.0)
    new_requests = False

    def miss(node: int) -> None:
        if status[node] == _PENDING:
            status[node] = _MISSED
            res.dropped.append(node)

    while True:
        while fi < len(future) and requested[future[fi]] <= now + EPS:
            status[future[fi]] = _PENDING
            fi += 1
            new_requests = True
        times = pos.times_to(m)
        if not policy.drops_itself:
            for node in np.flatnonzero((status == _PENDING) & (now + times > deadline + EPS)):
                miss(int(node))
        pending = np.flatnonzero(status == _PENDING).astype(np.int64)
        if len(pending) == 0 and fi >= len(future):
            break
        view = View(now, pos, times, pending, deadline, requested, m, done, new_requests)
        new_requests = False
        if len(pending):
            c0 = time.thread_time()
            t0 = time.perf_counter()
            decision = policy.decide(view)
            res.decision_ms.append((time.perf_counter() - t0) * 1e3)
            res.decision_cpu_ms.append((time.thread_time() - c0) * 1e3)
        else:
            decision = Decision(None)
        for dropped in decision.dropped:
            miss(dropped)
        for node in np.flatnonzero((status == _PENDING) & (now + times > deadline + EPS)):
            miss(int(node))  # the runner's check behind a policy that drops by itself
        target = decision.target
        if target is not None and status[target] != _PENDING:
            target = None  # never chase a dropped or finished task
        next_request = requested[future[fi]] if fi < len(future) else math.inf
        if target is None:
            if fi >= len(future):
                break
            now = max(now, float(next_request))
            continue
        way, _ = pos.waypoint(target, m)
        pos = head_for(pos, way, m)
        arrive = now + pos.remaining
        if next_request < arrive - EPS:
            dt = float(next_request) - now
            pos = step_towards(pos, dt)
            res.travel += dt
            now = float(next_request)
            continue
        res.travel += pos.remaining
        now = arrive
        pos = Position.at(way)
        if status[way] == _PENDING:
            status[way] = _DONE
            done[way] = True
            res.order.append(way)
            late = now - deadline[way]
            if late > EPS:
                res.late.append(way)
                res.lateness_total += late
                res.lateness_max = max(res.lateness_max, late)
    for node in np.flatnonzero(status == _PENDING):
        miss(int(node))
    res.missed = len(res.dropped) + len(res.late)
    res.end_t = now
    res.travel_closed = res.travel + float(pos.times_to(m)[0])
    return res
