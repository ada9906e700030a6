"""Run a scenario headless, in simulated time, as fast as the machine allows.

The loop is the one every ABBRA host runs (see :mod:`app.behaviors.library`)::

    obs = driver.advance(now); snap = lib.snapshot(obs, now)
    res = arbiter.step(snap, now); driver.apply(res.commands)

with a :class:`~app.robot.sim.SimDriver`, the :class:`~app.behaviors.Library` and the
:class:`~app.arbiter.Arbiter`. Tasks are requested when the clock reaches their ``at_s``
or the moment the task they wait ``after`` completes; a request made during one cycle joins
the auction on the next one (paper eq. 2). Nothing here knows which scenario it runs: the
completion order comes out of the auctions alone.

The run stops at ``duration_s`` or as soon as no task is left or pending.

Tasks bid as their ``bidding`` says (the task's, else the scenario's, unless ``run_scenario``
is given one for all): when any bids ``plus`` the drive mutex gets the library's plus rule
(:mod:`app.behaviors.plus_lookahead`) before the first cycle; otherwise nothing changes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.arbiter import Arbiter, Constraint, DeadlineReading, EventKind, LatePolicy
from app.behaviors import Library
from app.recording.capture import Capture
from app.robot.driver import Pose
from app.robot.sim import SimConfig, SimDriver
from app.robot.world import World, WorldObject
from app.scenarios.loader import Scenario, ScenarioError, TaskDef
from app.tasks import TaskSpec

#: Physics step of scenario runs (the sim's largest allowed step keeps long runs fast).
PHYSICS_DT_S = 0.05
#: How often the trajectory is sampled for the plots.
TRAIL_EVERY_S = 0.25


@dataclass(slots=True)
class TaskRecord:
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
            "constraint": None if self.deadline_s is None else "critical",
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
    tasks: list[TaskRecord]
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


def bidding_of(task: TaskDef, s: Scenario, override: str | None = None) -> str:
    """How ``task`` bids: ``override``, else its own ``bidding``, else the scenario's."""
    return override or task.bidding or s.bidding


def make_spec(
    task: TaskDef, index: int, now: float, s: Scenario, bidding: str | None = None
) -> TaskSpec:
    deadline_t = None if task.deadline_s is None else now + task.deadline_s
    return TaskSpec(
        id=f"t{index}",
        kind=task.kind,
        label=task.label,
        requested_t=now,
        target=task.target,
        object=task.object,
        deadline_t=deadline_t,
        constraint=Constraint(task.constraint),
        late_policy=LatePolicy(s.late_policy),
        reading=DeadlineReading(task.reading),
        bidding=bidding_of(task, s, bidding),
    )


def check(s: Scenario, lib: Library) -> None:
    """The checks that need the world: targets in free space, objects present, resources."""
    for i, task in enumerate(s.tasks):
        try:
            lib.validate(make_spec(task, i, 0.0, s))
        except ValueError as exc:
            raise ScenarioError(f"tasks[{i}].{exc}") from exc


def run_scenario(
    s: Scenario, bidding: str | None = None, on_cycle: Callable[[Capture], None] | None = None
) -> RunResult:
    """Run ``s`` to ``duration_s`` or until no task is left; deterministic for a seed.

    ``bidding`` (``paper`` or ``plus``), when given, is how every task bids; ``on_cycle``
    (the recorder) gets a :class:`~app.recording.capture.Capture` after every cycle."""
    if bidding not in (None, "paper", "plus"):
        raise ScenarioError(f"bidding: must be 'paper' or 'plus', got {bidding!r}")
    wall0 = time.perf_counter()
    world = build_world(s)
    config = SimConfig(seed=s.seed, max_speed_mps=s.max_speed_mps, physics_dt_s=PHYSICS_DT_S,
                       range_beams=48)  # fmt: skip
    lib = Library(world, map_known=s.map_known, max_speed_mps=s.max_speed_mps,
                  late_policy=s.late_policy)  # fmt: skip
    check(s, lib)
    try:
        driver = SimDriver(world, Pose(*s.pose), config=config, holding=s.holding)
    except ValueError as exc:
        raise ScenarioError(f"robot.{exc}") from exc
    arbiter = Arbiter(resources=sorted(driver.resources))
    modes = {bidding_of(t, s, bidding) for t in s.tasks}
    if "plus" in modes:
        lib.install_plus(arbiter)
    standing = lib.standing_goals()
    for g in standing:
        arbiter.add(g)
    labels = {g.id: g.label for g in standing}
    kinds: dict[str, str] = {}

    records = [
        TaskRecord(t.label, t.kind.value, f"t{i}", t.deadline_s, target=t.target,
                   object=t.object, reading=t.reading)
        for i, t in enumerate(s.tasks)
    ]  # fmt: skip
    by_id = {r.id: r for r in records}
    pending = list(range(len(s.tasks)))
    completed_at: dict[str, float] = {}
    finished_labels: set[str] = set()

    timeline: list[dict[str, Any]] = []
    winners: dict[str, list[tuple[float, str | None]]] = {r: [] for r in arbiter.resources}
    holders: dict[str, tuple[str, str] | None] = dict.fromkeys(arbiter.resources)
    trail: list[tuple[float, float, float]] = []
    events: list[dict[str, Any]] = []
    distance = 0.0
    last_xy: tuple[float, float] | None = None
    next_trail = 0.0

    dt = s.control_period_s
    cycle = 0
    now = 0.0
    while True:
        now = round(cycle * dt, 9)
        if now > s.duration_s + 1e-9:
            break
        # requests due now join before this cycle's step (they were made since the last one)
        for i in list(pending):
            task = s.tasks[i]
            if task.after is not None:
                if task.after not in completed_at:
                    continue
                due = max(task.at_s, completed_at[task.after])
            else:
                due = task.at_s
            if due <= now + 1e-9:
                spec = make_spec(task, i, due, s, bidding)
                goal = lib.build_goal(spec)
                arbiter.add(goal)
                new = by_id[spec.id]
                new.requested_t = due
                new.deadline_t = spec.deadline_t
                new.status = "active"
                labels[spec.id] = task.label
                pending.remove(i)
        obs = driver.advance(now)
        snap = lib.snapshot(obs, now)
        res = arbiter.step(snap, now)
        driver.apply(res.commands)
        if on_cycle is not None:
            on_cycle(Capture(now, cycle, obs, res, labels))
        cycle += 1

        for ev in res.events:
            rec = by_id.get(ev.task)
            if ev.kind is EventKind.WON and rec is not None and rec.first_won_t is None:
                rec.first_won_t = now
            if ev.kind is EventKind.ACTIVE and rec is not None and rec.first_bid_t is None:
                rec.first_bid_t = now
            if rec is None or ev.goal not in (None, ev.task):
                continue
            if ev.kind in (EventKind.COMPLETED, EventKind.MISSED, EventKind.FAILED,
                           EventKind.CANCELLED):  # fmt: skip
                rec.status = ev.kind.value
                rec.finished_t = now
                rec.detail = ev.detail
                finished_labels.add(rec.label)
                if ev.kind is EventKind.COMPLETED:
                    rec.completed_t = now
                    completed_at[rec.label] = now
                events.append({"t": _r(now), "task": rec.label, "kind": ev.kind.value,
                               "detail": ev.detail})  # fmt: skip
        for resource in arbiter.resources:
            held = res.holders.get(resource)
            if held != holders[resource]:
                holders[resource] = held
                task_label = labels.get(held[0]) if held else None
                kind = None
                if held is not None:
                    kind = kinds.get(held[1])
                    if kind is None:
                        kind = _behavior_kind(arbiter, held[1])
                        kinds[held[1]] = kind
                timeline.append(
                    {
                        "t": _r(now),
                        "resource": resource,
                        "task": task_label,
                        "behavior": kind,
                        "behavior_id": held[1] if held else None,
                    }
                )
                winners[resource].append((now, None if held is None else f"{kind} {task_label}"))

        p = obs.pose
        if last_xy is not None:
            distance += math.hypot(p.x_m - last_xy[0], p.y_m - last_xy[1])
        last_xy = (p.x_m, p.y_m)
        if now >= next_trail:
            trail.append((now, p.x_m, p.y_m))
            next_trail = now + TRAIL_EVERY_S

        live = [t for t in arbiter.unfinished() if t.id in by_id]  # standing goals never end
        # a pending task can still come unless it waits for one that ended without completing
        waiting = [
            i for i in pending
            if s.tasks[i].after is None or s.tasks[i].after not in finished_labels
            or s.tasks[i].after in completed_at
        ]  # fmt: skip
        if not live and not waiting:
            break

    final = driver.advance(now)
    trail.append((now, final.pose.x_m, final.pose.y_m))
    for rec in records:
        if rec.status == "active":
            left = arbiter.tasks.get(rec.id)
            rec.status = left.status.value if left is not None else "queued"
    return RunResult(
        scenario=s,
        sim_time_s=now,
        wall_time_s=time.perf_counter() - wall0,
        cycles=cycle,
        tasks=records,
        timeline=timeline,
        trail=trail,
        winners=winners,
        distance_m=distance,
        events=events,
        seen=lib.sightings(),
        bidding=modes.pop() if len(modes) == 1 else ("mixed" if modes else "paper"),
    )


def _behavior_kind(arbiter: Arbiter, behavior_id: str) -> str:
    for task in arbiter.tasks.values():
        for _, b in task.leaves():
            if b.id == behavior_id:
                return b.kind
    return behavior_id
