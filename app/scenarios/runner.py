"""Run a scenario headless, in simulated time, as fast as the machine allows.

It is the service's own control loop (:class:`~app.runtime.control.ControlLoop`) with a
:class:`~app.robot.sim.SimDriver`, the :class:`~app.behaviors.Library`, an in-memory store
and a :class:`~app.clock.SimulatedClock`, stepped back to back with no thread and
no pacing. The scenario's tasks come from the loop's one scheduler
(:mod:`app.scenarios.schedule`): requested at ``at_s`` or the moment the task they wait
``after`` completed, joining the auction in the first cycle at or after that instant. So
``abbra serve --scenario FILE`` (the same loop, paced) gives the same completion order.
Nothing here knows which scenario it runs: the order comes out of the auctions alone.

The run stops at ``duration_s`` or as soon as no task is left or can still come. A
:class:`Tracker` listens to each cycle's state for the result: the winners timeline, the
trajectory, the final events.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.arbiter import Constraint, DeadlineReading, LatePolicy
from app.behaviors import Library
from app.clock import SimulatedClock
from app.recording.capture import Capture
from app.robot.driver import Pose
from app.robot.sim import SimConfig, SimDriver
from app.robot.world import World, WorldObject
from app.runtime.control import ControlLoop
from app.scenarios.loader import Scenario, ScenarioError, TaskDef
from app.scenarios.schedule import Schedule, schedule_of
from app.scenarios.tracking import Tracker
from app.settings import Settings
from app.store import Store
from app.tasks import TaskSpec

#: Physics step of scenario runs (the sim's largest allowed step keeps long runs fast).
PHYSICS_DT_S = 0.05
#: How often the trajectory is sampled for the plots.
TRAIL_EVERY_S = 0.25


@dataclass(slots=True)
class TaskRow:
    label: str
    kind: str
    id: str
    deadline_s: float | None
    status: str = "queued"
    requested_t: float | None = None
    completed_t: float | None = None
    finished_t: float | None = None
    deadline_t: float | None = None
    first_won_t: float | None = None
    first_bid_t: float | None = None
    detail: str | None = None
    target: tuple[float, float] | None = None
    object: str | None = None
    reading: str = "finish"
    constraint: str | None = None
    """``critical`` or ``preferred`` for a task with a deadline, else ``None``."""

    @property
    def late(self) -> bool:
        if self.deadline_t is None:
            return False
        if self.status == "missed":
            return True
        if self.reading == "start":
            started = self.first_won_t if self.first_won_t is not None else self.completed_t
            return started is not None and started > self.deadline_t + 1e-9
        return self.completed_t is not None and self.completed_t > self.deadline_t + 1e-9

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "id": self.id,
            "kind": self.kind,
            "status": self.status,
            "requested_t": _r(self.requested_t),
            "completed_t": _r(self.completed_t),
            "finished_t": _r(self.finished_t),
            "deadline_t": _r(self.deadline_t),
            "late": self.late,
            "constraint": self.constraint,
            "reading": self.reading,
            "first_bid_t": _r(self.first_bid_t),
            "first_won_t": _r(self.first_won_t),
            "target": list(self.target) if self.target else None,
            "object": self.object,
            "detail": self.detail,
        }


@dataclass(slots=True)
class RunResult:
    scenario: Scenario
    sim_time_s: float
    wall_time_s: float
    cycles: int
    tasks: list[TaskRow]
    timeline: list[dict[str, Any]]
    trail: list[tuple[float, float, float]]
    """(t, x, y) samples of the robot's position."""
    winners: dict[str, list[tuple[float, str | None]]]
    """Per resource: (t, label of the winning behavior or None) at each change."""
    distance_m: float
    events: list[dict[str, Any]] = field(default_factory=list)
    seen: dict[str, tuple[float, float]] = field(default_factory=dict)
    bidding: str = "paper"
    """``paper``, ``plus`` or ``mixed``: how the run's tasks bid."""

    @property
    def order(self) -> list[str]:
        done = [t for t in self.tasks if t.status == "completed" and t.completed_t is not None]
        done.sort(key=lambda t: t.completed_t or 0.0)
        return [t.label for t in done]

    @property
    def missed(self) -> list[str]:
        return [t.label for t in self.tasks if t.status == "missed"]

    def switches(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for res, changes in self.winners.items():
            out[res] = max(0, len(changes) - 1)
        return out

    def to_dict(self) -> dict[str, Any]:
        s = self.scenario
        return {
            "scenario": s.name,
            "sim_time_s": _r(self.sim_time_s),
            "wall_time_s": round(self.wall_time_s, 3),
            "cycles": self.cycles,
            "order": self.order,
            "missed": self.missed,
            "tasks": [t.to_dict() for t in self.tasks],
            "timeline": self.timeline,
            "switches": self.switches(),
            "distance_m": round(self.distance_m, 2),
            "expect": {
                "order": list(s.expect_order) if s.expect_order is not None else None,
                "missed": list(s.expect_missed) if s.expect_missed is not None else None,
            },
            "matches_expect": self.matches_expect(),
            "map_known": s.map_known,
            "late_policy": s.late_policy,
            "seed": s.seed,
            "bidding": self.bidding,
            "events": self.events,
        }

    def matches_expect(self) -> bool | None:
        s = self.scenario
        if s.expect_order is None and s.expect_missed is None:
            return None
        ok = s.expect_order is None or list(s.expect_order) == self.order
        if s.expect_missed is not None:
            ok = ok and sorted(s.expect_missed) == sorted(self.missed)
        return ok


def _r(v: float | None) -> float | None:
    return None if v is None else round(v, 3)


def build_world(s: Scenario) -> World:
    objects = [
        WorldObject(o.name, o.color, o.position, known=o.known, portable=o.portable,
                    radius_m=o.radius_m)
        for o in s.objects
    ]  # fmt: skip
    if s.occupancy is not None:
        return World.from_map(s.occupancy, objects)
    return World.build(s.size_m, [list(w) for w in s.walls], objects)


def sim_config(s: Scenario) -> SimConfig:
    """The simulation of a scenario run (``serve --scenario`` simulates it the same way)."""
    return SimConfig(seed=s.seed, max_speed_mps=s.max_speed_mps, physics_dt_s=PHYSICS_DT_S,
                     range_beams=48)  # fmt: skip


def check(s: Scenario, lib: Library) -> None:
    """The checks that need the world: targets in free space, objects present, resources."""
    for i, task in enumerate(s.tasks):
        deadline_t = None if task.deadline_s is None else task.deadline_s
        spec = TaskSpec(
            id=f"t{i}", kind=task.kind, label=task.label, requested_t=0.0, target=task.target,
            object=task.object, deadline_t=deadline_t, constraint=Constraint(task.constraint),
            late_policy=LatePolicy(s.late_policy), reading=DeadlineReading(task.reading),
        )  # fmt: skip
        try:
            lib.validate(spec)
        except ValueError as exc:
            raise ScenarioError(f"tasks[{i}].{exc}") from exc


def run_scenario(
    s: Scenario, bidding: str | None = None, on_cycle: Callable[[Capture], None] | None = None
) -> RunResult:
    """Run ``s`` to ``duration_s`` or until no task is left; deterministic for a seed.

    ``bidding`` (``paper`` or ``plus``), when given, is how every task bids; ``on_cycle``
    gets each cycle's :class:`Capture` (the recorder)."""
    if bidding not in (None, "paper", "plus"):
        raise ScenarioError(f"bidding: must be 'paper' or 'plus', got {bidding!r}")
    wall0 = time.perf_counter()
    world = build_world(s)
    lib = Library(world, map_known=s.map_known, max_speed_mps=s.max_speed_mps,
                  late_policy=s.late_policy)  # fmt: skip
    check(s, lib)
    try:
        driver = SimDriver(world, Pose(*s.pose), config=sim_config(s), holding=s.holding)
    except ValueError as exc:
        raise ScenarioError(f"robot.{exc}") from exc
    settings = Settings(
        db=":memory:", late_policy=s.late_policy,  # type: ignore[arg-type]
        max_active_tasks=len(s.tasks) + 1, recent_tasks=len(s.tasks) + 1,
    )  # fmt: skip
    schedule = schedule_of(s, bidding, fixed_ids=True)
    loop = ControlLoop(
        driver=driver, library=lib, world=world, settings=settings, clock=SimulatedClock(),
        store=Store(":memory:"), late_policy=LatePolicy(s.late_policy), schedule=schedule,
        period_s=s.control_period_s,
    )  # fmt: skip
    tracker = Tracker(loop, on_cycle)
    loop.add_listener(tracker)
    now = asyncio.run(_drive(loop, schedule, s.duration_s, driver))
    modes = {bidding_of(t, s, bidding) for t in s.tasks}
    return RunResult(
        scenario=s,
        sim_time_s=now,
        wall_time_s=time.perf_counter() - wall0,
        cycles=loop.cycles,
        tasks=[_row(s, i, loop, schedule, tracker) for i in range(len(s.tasks))],
        timeline=tracker.timeline,
        trail=tracker.trail,
        winners=tracker.winners,
        distance_m=tracker.distance_m,
        events=tracker.events,
        seen=lib.sightings(),
        bidding=modes.pop() if len(modes) == 1 else ("mixed" if modes else "paper"),
    )


def bidding_of(task: TaskDef, s: Scenario, override: str | None = None) -> str:
    """How ``task`` bids: ``override``, else its own ``bidding``, else the scenario's."""
    return override or task.bidding or s.bidding


async def _drive(loop: ControlLoop, schedule: Schedule, duration_s: float, driver: Any) -> float:
    """Cycles until ``duration_s`` or until nothing is left to do; the final robot time."""
    await loop.start()
    try:
        while True:
            now = loop.now
            if now > duration_s + 1e-9:
                break
            await loop.step()
            ended = {
                label: r.status
                for label, tid in schedule.ids.items()
                if (r := loop.table.get(tid)) is not None and r.finished
            }
            if not loop.state.tasks and not schedule.can_come(ended):
                break
        await driver.read(now)  # the physics up to the end, for the last trail point
        return now
    finally:
        await loop.shutdown()


def _row(s: Scenario, i: int, loop: ControlLoop, schedule: Schedule, tr: Tracker) -> TaskRow:
    task = s.tasks[i]
    constraint = None if task.deadline_s is None else task.constraint
    row = TaskRow(task.label, task.kind.value, f"t{i}", task.deadline_s, target=task.target,
                  object=task.object, reading=task.reading, constraint=constraint)  # fmt: skip
    record = loop.table.get(row.id) if task.label in schedule.ids else None
    if record is None:
        return row
    spec = record.spec
    row.requested_t, row.deadline_t = spec.requested_t, spec.deadline_t
    row.first_won_t, row.first_bid_t = tr.first_won.get(row.id), tr.first_bid.get(row.id)
    if record.finished:
        row.status, row.finished_t = record.status, record.finished_t
        row.detail = tr.detail.get(row.id)
        if record.status == "completed":
            row.completed_t = record.finished_t
    else:
        row.status = "active" if record.status == "active" else "queued"
    return row
