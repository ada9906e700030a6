"""The goal a task request becomes, with its behaviors (paper section 4.1).

==========  ==============================================================================
``goto``    :class:`~app.behaviors.drive.GotoBehavior` on the drive
``visit``   a goto to the marker when its position is known, else a search-and-approach
``find``    a :class:`~app.arbiter.ParallelBehavior`: camera child and drive child
``pick``    an approach on the drive (goto or search) and a :class:`Grip` on the gripper
``drop``    a carrying goto on the drive (while holding) and a :class:`Release`
==========  ==============================================================================

The time constraint is the request's own (``TaskSpec.time_constraint()``): its deadline,
constraint, reading and late policy (the request's, or the server's default filled in
where the request is made). A lone goto estimates itself, so thousands of them bid in
columns (:mod:`app.arbiter.bidder_groups`); the other goals judge their lateness by the
drive leg's plain estimate (path over speed).
"""

from __future__ import annotations

from collections.abc import Callable

from app.arbiter import (
    Behavior,
    Constraint,
    DeadlineReading,
    Goal,
    ParallelBehavior,
    TimeConstraint,
)
from app.behaviors.drive import GotoBehavior
from app.behaviors.gripper import REACH_M, Grip, Release
from app.behaviors.seek import CenterCamera, SeekDrive
from app.behaviors.snapshot import Snapshot
from app.robot.world import World, WorldObject
from app.tasks import TaskKind, TaskSpec

Point = tuple[float, float]

#: A visit is done when the robot is this close to the marker.
VISIT_ARRIVE_M = 0.6


def task_goal(spec: TaskSpec, world: World) -> tuple[Goal, GotoBehavior | SeekDrive | None]:
    """The goal (``goal.id == spec.id``) for a validated request, and its drive behavior."""
    time = spec.time_constraint()  # the task's own late policy (the request's or the default)
    tid = spec.id
    drive: GotoBehavior | SeekDrive | None
    behaviors: list[Behavior | ParallelBehavior]
    meta = {"kind": spec.kind.value, "label": spec.label}
    if spec.kind is TaskKind.GOTO:
        assert spec.target is not None
        drive = GotoBehavior(
            f"{tid}:goto", spec.target, kind="goto", must_finish_by=_finish_by(time)
        )
        behaviors = [drive]
    elif spec.kind is TaskKind.VISIT:
        obj = _object(spec, world)
        if obj.known:
            drive = GotoBehavior(
                f"{tid}:visit", obj.position, arrive_m=VISIT_ARRIVE_M, kind="visit",
                must_finish_by=_finish_by(time),
            )  # fmt: skip
        else:
            drive = SeekDrive(
                f"{tid}:visit",
                obj,
                world,
                has_deadline=time is not None,
                arrive_m=VISIT_ARRIVE_M,
                kind="visit",
            )
        behaviors = [drive]
    elif spec.kind is TaskKind.FIND:
        obj = _object(spec, world)
        drive = SeekDrive(f"{tid}:seek", obj, world, has_deadline=time is not None)
        camera = CenterCamera(f"{tid}:camera", obj)
        children = [Goal(f"{tid}/drive", [drive]), Goal(f"{tid}/camera", [camera])]
        behaviors = [ParallelBehavior(f"{tid}:find", children, latch=False)]
    elif spec.kind is TaskKind.PICK:
        obj = _object(spec, world)
        drive = _approach(tid, obj, time, world)
        grip = Grip(f"{tid}:grip", obj.name, _locator(obj))
        behaviors = [drive, grip]

        def picked(s: Snapshot, now: float, name: str = obj.name) -> bool:
            return s.holding == name

        goal = Goal(
            tid, behaviors, label=spec.label, time=time, start=spec.requested_t, meta=meta,
            achieved=picked, estimate=_estimator(drive),
        )  # fmt: skip
        return goal, drive
    else:  # DROP
        assert spec.target is not None
        drive = GotoBehavior(
            f"{tid}:carry", spec.target, kind="carry", when=lambda s: s.holding is not None,
            must_finish_by=_finish_by(time),
        )  # fmt: skip
        release = Release(f"{tid}:release", spec.target)
        behaviors = [drive, release]
    # a lone goto estimates itself (GotoBehavior.estimate): it can then bid in columns
    alone = isinstance(drive, GotoBehavior) and behaviors == [drive]
    goal = Goal(
        tid, behaviors, label=spec.label, time=time, start=spec.requested_t, meta=meta,
        estimate=None if alone else _estimator(drive),
    )  # fmt: skip
    return goal, drive


def _estimator(drive: GotoBehavior | SeekDrive | None) -> Callable[[Snapshot, float], float]:
    """The goal's plain time-to-finish (path / speed), which the drop policy judges."""

    def estimate(snapshot: Snapshot, now: float) -> float:
        return 0.0 if drive is None else drive.estimate_s(snapshot)

    return estimate


def _approach(
    tid: str, obj: WorldObject, time: TimeConstraint | None, world: World
) -> GotoBehavior | SeekDrive:
    """The drive leg of a pick. It sits out while the gripper holds something else: the
    pick could not finish there, and the drop that empties the gripper must get the base."""

    def free_hand(s: Snapshot, name: str = obj.name) -> bool:
        return s.holding is None or s.holding == name

    if obj.known:
        return GotoBehavior(
            f"{tid}:approach", obj.position, arrive_m=REACH_M - 0.15, kind="approach",
            when=free_hand, must_finish_by=_finish_by(time),
        )  # fmt: skip
    return SeekDrive(
        f"{tid}:approach",
        obj,
        world,
        has_deadline=time is not None,
        arrive_m=REACH_M - 0.15,
        kind="approach",
        when=free_hand,
    )


def _locator(obj: WorldObject) -> Callable[[Snapshot], Point | None]:
    def where(snapshot: Snapshot) -> Point | None:
        seen = snapshot.sightings.get(obj.name)
        if seen is not None:
            return seen.position
        return obj.position if obj.known else None

    return where


def _object(spec: TaskSpec, world: World) -> WorldObject:
    obj = world.object(spec.object or "")
    if obj is None:
        raise ValueError(f"object: no object named {spec.object!r} in the world")
    return obj


def _finish_by(time: TimeConstraint | None) -> float | None:
    """The deadline a goto must finish by, when it is critical and read as "finish by"."""
    if time is None or time.constraint is not Constraint.CRITICAL:
        return None
    return time.deadline if time.reading is DeadlineReading.FINISH else None
