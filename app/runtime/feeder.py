"""The scenario feeder: ``abbra serve --scenario NAME`` also requests the scenario's tasks.

Each task of the scenario is submitted through the ordinary intake (validated, persisted,
on the stream) when its time comes: at ``at_s`` robot seconds after the service started, or,
with ``after = "label"``, the moment that task completed. Submissions carry the idempotency
key ``scenario:<name>:<label>``, so a restart on the same database does not request them
twice. :class:`Schedule` is the pure part (what is due now); :func:`feed` the async driver.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from app.arbiter.goal import Constraint, DeadlineReading
from app.runtime.intake import RequestError, TaskRequest
from app.tasks import TaskKind

if TYPE_CHECKING:
    from app.runtime.loop import Runtime

log = logging.getLogger("abbra.feeder")


@dataclass(frozen=True, slots=True)
class ScheduledTask:
    label: str
    request: TaskRequest
    at_s: float = 0.0
    after: str | None = None


class Schedule:
    """Which scheduled tasks are due, given the time since start and what has completed."""

    def __init__(self, tasks: Sequence[ScheduledTask]) -> None:
        self.waiting: list[ScheduledTask] = list(tasks)

    def due(self, elapsed_s: float, completed: set[str]) -> list[ScheduledTask]:
        ready = [
            t
            for t in self.waiting
            if (t.after in completed if t.after is not None else elapsed_s >= t.at_s)
        ]
        self.waiting = [t for t in self.waiting if t not in ready]
        return ready

    def __len__(self) -> int:
        return len(self.waiting)


def schedule_of(scenario: Any) -> Schedule:
    """A schedule from a loaded scenario (``app.scenarios.loader.Scenario``)."""
    items = []
    for t in scenario.tasks:
        request = TaskRequest(
            kind=TaskKind(t.kind),
            target=None if t.target is None else (float(t.target[0]), float(t.target[1])),
            object=t.object,
            deadline_s=t.deadline_s,
            constraint=Constraint(t.constraint),
            reading=DeadlineReading(t.reading),
            label=t.label,
            requester=f"scenario:{scenario.name}",
            bidding=_bidding(t, scenario),
        )
        items.append(ScheduledTask(t.label, request, float(t.at_s), t.after))
    return Schedule(items)


def _bidding(task: Any, scenario: Any) -> str | None:
    """The task's own ``bidding``, else ``plus`` if the scenario asks for it, else ``None``
    (the server's ``--bidding``): a file that says nothing leaves the choice to the server."""
    own = getattr(task, "bidding", None)
    if own is not None:
        return str(own)
    return "plus" if getattr(scenario, "bidding", "paper") == "plus" else None


async def feed(runtime: Runtime, schedule: Schedule, name: str) -> None:
    """Submit scheduled tasks as they fall due; returns when none is left."""
    start_s = runtime.now
    ids: dict[str, str] = {}
    while len(schedule):
        completed = {
            label for label, task_id in ids.items() if runtime.tasks.status(task_id) == "completed"
        }
        for item in schedule.due(runtime.now - start_s, completed):
            try:
                record, _ = await runtime.submit(
                    item.request, idempotency_key=f"scenario:{name}:{item.label}"
                )
            except RequestError as exc:
                log.warning("scenario task %r refused: %s", item.label, exc.message)
                continue
            ids[item.label] = record.id
        await runtime.next_cycle()
