"""A robot's predicted schedule: its own auction rolled forward over its open tasks.

:func:`robot_schedule` gathers, for the tasks an arbiter holds, where each one drives to
(:meth:`Library.drive_goal <app.behaviors.library.Library.drive_goal>`), how long the
robot needs to get there (the oracle's path over the nominal speed) and between the
places (:meth:`Library.travel_matrix <app.behaviors.library.Library.travel_matrix>`),
each task's deadline and whether the drop policy may end it, and hands them to the pure
:func:`app.plus.predict_schedule`, which rolls the robot's auction forward (the drive
mutex's rule: ``paper`` or ``plus``). A fleet asks each robot this to see who would
serve a new task in time. Tasks without a place yet (an unseen search) are left out.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from app.arbiter import Arbiter, Goal
from app.behaviors.library import Library
from app.behaviors.snapshot import Snapshot
from app.plus import Schedule, predict_schedule
from app.robot.driver import DRIVE

Point = tuple[float, float]


def robot_schedule(
    library: Library,
    arbiter: Arbiter,
    snapshot: Snapshot,
    now: float,
    *,
    tasks: Iterable[Goal] | None = None,
    rule: str | None = None,
) -> Schedule:
    """When this robot would reach each of its open ``tasks`` (default: every unfinished
    task of ``arbiter``), predicted by rolling its own auction forward (pure: nothing is
    changed). ``rule`` defaults to the drive mutex's (``paper`` or ``plus``)."""
    ids: list[str] = []
    points: list[Point] = []
    deadline: list[float] = []
    droppable: list[bool] = []
    starts: list[float] = []
    for goal in arbiter.unfinished() if tasks is None else tasks:
        point = next(
            (
                p
                for _, b in goal.leaves()
                if b.resource == DRIVE and (p := library.drive_goal(b.id)) is not None
            ),
            None,
        )
        if point is None:
            continue
        ids.append(goal.id)
        points.append(point)
        tc = goal.time
        deadline.append(math.nan if tc is None else tc.deadline)
        droppable.append(tc is not None and tc.droppable)
        starts.append(now if goal.start is None else goal.start)
    speed = library.max_speed_mps
    time_left = np.array([snapshot.distance_to(p) / speed for p in points], dtype=np.float64)
    between = library.travel_matrix(points) if points else np.zeros((0, 0))
    mutex = arbiter.mutexes.get(DRIVE)
    name = rule or (mutex.rule.name if mutex is not None else "paper")
    timed = [s for s, d in zip(starts, deadline, strict=True) if d == d]
    return predict_schedule(
        now,
        ids,
        time_left,
        np.array(deadline, dtype=np.float64),
        between,
        start=min(timed, default=now),
        rule=name,
        droppable=np.array(droppable, dtype=bool),
    )
