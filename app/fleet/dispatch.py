"""What the fleet's dispatcher re-auctions on a tick, one task at a time, and why.

:func:`due` walks the unfinished tasks and picks those to offer again: a task without a
robot; one whose robot is unknown since a restart; one its live robot stopped listing (it
dropped it); a queued one its robot predicts will miss while another robot might make it.
Each pick gets a back-off (``reauction_after``) so a task nobody else can take is not offered
on every tick. The service runs the picks (:meth:`FleetService._reauction`); re-planning
many tasks at once is :mod:`app.fleet.replanner`'s.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

from app.fleet.records import FleetTask

MISSING_GRACE_S = 3.0
"""A live robot's plan may leave out an acknowledged task this long (its final event in flight)."""
REAUCTION_BACKOFF_S = 5.0
RETRY_S = 1.0


@dataclass(frozen=True, slots=True)
class Reauction:
    task: FleetTask
    why: str
    exclude: list[str] = field(default_factory=list)
    only_if_feasible: bool = False
    """Move it only to a robot that can make its deadline (else it stays)."""


def due(
    tasks: Iterable[FleetTask],
    alive: Collection[str],
    known: Collection[str],
    mono: float,
    *,
    grace_over: bool,
) -> list[Reauction]:
    """The tasks to offer again now (``alive``: live robots; ``known``: every robot heard
    from; ``grace_over``: long enough since start that an unheard robot is gone)."""
    out = []
    for task in tasks:
        if task.finished or task.pinned or mono < task.reauction_after:
            continue
        if task.robot is None:
            if alive:
                task.reauction_after = mono + RETRY_S
                out.append(Reauction(task, "unassigned"))
        elif task.robot not in alive and grace_over and task.robot not in known:
            task.reauction_after = mono + RETRY_S  # assigned before a restart to a robot unseen
            out.append(Reauction(task, "robot unknown", [task.robot]))
        elif task.missing_since is not None and mono - task.missing_since > MISSING_GRACE_S:
            task.reauction_after = mono + REAUCTION_BACKOFF_S
            out.append(Reauction(task, "robot dropped it"))
        elif task.feasible is False and task.status == "queued" and len(alive) > 1:
            task.reauction_after = mono + REAUCTION_BACKOFF_S
            out.append(Reauction(task, "predicted miss", [task.robot], only_if_feasible=True))
    return out
