"""The fleet's picture of every robot's plan, in allocation terms, and what re-planning moves.

Between requests the fleet service runs :func:`app.fleet.allocation.replan` (the online
benchmark's step, with the same :data:`~app.fleet.allocation.ONLINE` settings) on a
:class:`Mirror`: one :class:`~app.fleet.allocation.RobotPlan` per robot, built from its
latest heartbeat (where it stands, the task it is doing now, its queued tasks in its own
order) and checked against the ledger, which is the truth about who holds which attempt.

A robot is mirrored only when the two agree exactly: the heartbeat lists every unfinished
task the ledger gives it, at the ledger's attempt, and nothing else; it is running; it says
how fast it drives (``drive_mps`` times its clock's ``speed``: travel is straight lines at
the slowest robot's metres per wall second); every task it
holds has a place and none is pinned; at most the first task is started (``active``).
Any other robot is left out (:attr:`Mirror.unsettled` says why) and neither gives nor
takes a task. The started task is never a stop: as in the benchmark, a robot commits to a
task when it sets off for it, so the plan starts where and when that task ends.

A queued task the mirror predicts to miss is taken out of its robot's stops into
:attr:`Mirror.unplaced` (the benchmark's waiting pool: re-planning tries to place it); one
no robot can reach in time any more is left out altogether. A task re-planning does not
place stays with its robot. Times are wall seconds from the mirror's instant (0). Pure.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from datetime import datetime

from app.fleet.allocation import ONLINE, Replan, RobotPlan, Task, predict, replan
from app.fleet.records import FleetTask
from app.fleet.robots import RobotEntry
from app.fleet.routes import EPS, Travel, euclidean

IN_FLIGHT = "its plan and the ledger differ (an order or an event in flight)"


@dataclass(frozen=True, slots=True, order=True)
class Move:
    """Re-planning gives ``task`` (now at ``attempt`` on ``source``) to ``target``."""

    task: str
    attempt: int
    source: str
    target: str

    def still_valid(self, task: FleetTask) -> bool:
        """The task is where it was when the mirror was taken, and not started."""
        return (
            not task.finished
            and task.robot == self.source
            and task.attempt == self.attempt
            and task.status == "queued"
        )


@dataclass
class Mirror:
    plans: dict[str, RobotPlan] = field(default_factory=dict)
    tasks: dict[str, Task] = field(default_factory=dict)
    unplaced: list[str] = field(default_factory=list)
    """Queued tasks predicted to miss where they are."""
    holder: dict[str, tuple[str, int]] = field(default_factory=dict)
    """Task id -> (robot, attempt) for every task in a plan or in ``unplaced``."""
    unsettled: dict[str, str] = field(default_factory=dict)
    """Robots left out, with the reason."""
    in_flight: set[str] = field(default_factory=set)
    """The robots left out only because an order or an event is on its way (worth a wait)."""
    mps: float = 1.0
    """Metres per wall second (the slowest mirrored robot's)."""

    @property
    def travel(self) -> Travel:
        return euclidean(self.mps)

    def moves(self, plans: Mapping[str, RobotPlan]) -> list[Move]:
        """The tasks ``plans`` (re-planned from this mirror) give to another robot."""
        out = []
        for rid, plan in plans.items():
            for tid in plan.stops:
                source, attempt = self.holder[tid]
                if source != rid:
                    out.append(Move(tid, attempt, source, rid))
        return out

    def replan(self, batch: int, settings: Replan = ONLINE, seed: int = 0) -> list[Move]:
        """:func:`app.fleet.allocation.replan` of this mirror; the tasks it moves."""
        if not self.plans:
            return []
        plans, _ = replan(
            self.plans,
            self.tasks,
            0.0,
            self.travel,
            unplaced=self.unplaced,
            batch=batch,
            settings=settings,
            seed=seed,
        )
        return self.moves(plans)


def mirror(robots: Iterable[RobotEntry], tasks: Iterable[FleetTask], now: datetime) -> Mirror:
    """The mirror of the live ``robots`` holding the unfinished ``tasks`` at ``now``."""

    def secs(at: datetime) -> float:
        return (at - now).total_seconds()

    by_robot: dict[str, list[FleetTask]] = {}
    for t in tasks:
        if not t.finished and t.robot is not None:
            by_robot.setdefault(t.robot, []).append(t)
    m = Mirror()
    kept: list[tuple[RobotEntry, dict[str, FleetTask]]] = []
    for entry in robots:
        mine = {t.id: t for t in by_robot.get(entry.id, [])}
        why = _unsettled(entry, mine)
        if why is None:
            kept.append((entry, mine))
        else:
            m.unsettled[entry.id] = why
            if why == IN_FLIGHT:
                m.in_flight.add(entry.id)
    if not kept:
        return m
    m.mps = min(float(e.hb.drive_mps or 1.0) * e.hb.speed for e, _ in kept)
    travel = m.travel
    for entry, mine in kept:
        hb = entry.hb
        for p in hb.plan:
            t = mine[p.id]
            assert t.order.target is not None  # checked by _unsettled
            deadline = math.inf if t.order.deadline_at is None else secs(t.order.deadline_at)
            m.tasks[t.id] = Task(t.id, (t.order.target.x, t.order.target.y), deadline)
        point, free_at = (hb.pose.x, hb.pose.y), 0.0
        if hb.plan and hb.plan[0].status == "active":
            first = hb.plan[0]
            assert first.eta_at is not None  # checked by _unsettled
            point, free_at = m.tasks[first.id].point, max(0.0, secs(first.eta_at))
        stops = tuple(p.id for p in hb.plan if p.status == "queued")
        plan = RobotPlan(entry.id, point, free_at, stops)
        late = set(predict(plan, m.tasks, 0.0, travel).late)
        while late:  # (fewer stops never make the others later: one pass; bounded anyway)
            m.unplaced.extend(t for t in plan.stops if t in late)
            plan = replace(plan, stops=tuple(t for t in plan.stops if t not in late))
            late = set(predict(plan, m.tasks, 0.0, travel).late)
        m.plans[entry.id] = plan
        for tid in stops:
            m.holder[tid] = (entry.id, mine[tid].attempt)
    reachable = []
    for tid in m.unplaced:
        task = m.tasks[tid]
        soonest = min(p.start(0.0) + travel(p.point, task.point) for p in m.plans.values())
        if soonest <= task.deadline + EPS:
            reachable.append(tid)
    m.unplaced = reachable
    placed = {t for p in m.plans.values() for t in p.stops} | set(reachable)
    m.holder = {t: h for t, h in m.holder.items() if t in placed}
    return m


def _unsettled(entry: RobotEntry, mine: Mapping[str, FleetTask]) -> str | None:
    """Why this robot's heartbeat cannot be mirrored now (``None``: it can)."""
    hb = entry.hb
    if hb.mode != "running":
        return f"mode {hb.mode}"
    if hb.drive_mps is None or hb.drive_mps <= 0 or hb.speed <= 0:
        return "no drive speed in its heartbeat"
    if {p.id: p.attempt for p in hb.plan} != {t.id: t.attempt for t in mine.values()}:
        return IN_FLIGHT
    for k, p in enumerate(hb.plan):
        t = mine[p.id]
        if t.pinned or t.order.target is None or not t.acked:
            return f"task {t.id}: pinned, without a place, or not acknowledged"
        if p.status not in ("queued", "active") or (p.status == "active" and k > 0):
            return f"task {t.id}: {p.status} at place {k} of its plan"
        if p.status == "active" and p.eta_at is None:
            return f"task {t.id}: started, no eta"
    return None
