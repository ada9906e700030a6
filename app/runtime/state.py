"""The frozen per-cycle state the control loop publishes: what every reader reads.

After each cycle (and after each command it answers) the loop swaps in a new
:class:`CycleState`; readers on other threads (the HTTP routes, the stream, the recorder,
the fleet agent) take ``handle.state`` once and read that object only, so what they see is
one consistent instant. Nothing in it changes after publication: records are immutable
(:class:`~app.runtime.taskrecord.TaskRecord`), mappings are fresh copies the loop no longer
touches. The REST and stream JSON are pure functions of it (:mod:`app.runtime.views`).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from app.robot.driver import Observation
from app.runtime.taskrecord import Event, TaskRecord
from app.tasks import plain_reduce

log = logging.getLogger("abbra.runtime")

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class TaskEvent:
    """One task event and the task's record right after it."""

    task: TaskRecord
    event: Event
    stream: bool = True
    """Whether the stream shows it (``won``/``lost`` are in the event log only, unless the
    server sends every event; a task's first ``won`` is shown: it sets ``started_t``)."""
    __reduce__ = plain_reduce


@dataclass(frozen=True, slots=True)
class CycleState:
    t: float
    """Robot seconds of the latest cycle."""
    cycle: int
    clock_t: float
    """The robot clock when this state was published (after the cycle's tick)."""
    period_s: float = 0.05
    """Robot seconds per cycle (a scenario may set its own)."""
    mode: str = "running"
    """``running`` | ``estopped`` | ``fault``."""
    estop: bool = False
    fault: str | None = None
    obs: Observation | None = None
    """The cycle's reading: pose, velocity, ranges, blobs, camera, gripper, driver status."""
    holders: Mapping[str, tuple[str, str] | None] = field(default_factory=dict)
    """Per resource: (task id, behavior id) of the winner, or ``None``."""
    auctions: Mapping[str, Any] = field(default_factory=dict)
    """Per resource: the round's ``AuctionRecord`` (bids, metrics, levels, winner)."""
    events: tuple[TaskEvent, ...] = ()
    """Task events since the previous state (commands and this cycle)."""
    tasks: Mapping[str, TaskRecord] = field(default_factory=dict)
    """Unfinished tasks by id, in submission order."""
    estimates: Mapping[str, float] = field(default_factory=dict)
    """Live estimate (seconds left) per unfinished task; ETA = ``t`` + estimate."""
    recent: Mapping[str, TaskRecord] = field(default_factory=dict)
    """A bounded cache of recently finished tasks (older ones are in the store)."""
    trail: tuple[Point, ...] = ()
    path: tuple[Point, ...] | None = None
    """The drive holder's planned path, when it has one."""
    sightings: Mapping[str, Point] = field(default_factory=dict)
    """Where the robot believes the objects it has seen are."""
    seen: frozenset[str] = frozenset()
    objects: Mapping[str, Point] = field(default_factory=dict)
    """True object positions, from a simulated driver (empty for a real robot)."""
    driver: Mapping[str, Any] = field(default_factory=dict)
    """``driver.info()`` plus its ``name``."""
    labels: Mapping[str, str] = field(default_factory=dict)
    """Labels of standing goals (safe-avoid) that are not tasks."""
    running: bool = False
    """Whether a :class:`~app.runtime.thread.LoopThread` paces the loop."""
    mono: float = 0.0
    """Monotonic seconds when the latest cycle completed (the watchdog's and health's)."""
    store: Mapping[str, Any] = field(default_factory=dict)
    """What the store could not commit yet (``/healthz``): ``unsaved`` entries, their
    ``unsaved_tasks``, ``estop_saved``, ``dropped`` at the limit, ``errors`` so far."""

    def task(self, task_id: str) -> TaskRecord | None:
        """An unfinished or recently finished task (others: ask the store)."""
        return self.tasks.get(task_id) or self.recent.get(task_id)

    def label_of(self, task_id: str | None) -> str | None:
        if task_id is None:
            return None
        record = self.task(task_id)
        return record.spec.label if record is not None else self.labels.get(task_id, task_id)

    def public(self, record: TaskRecord) -> dict[str, Any]:
        """A task's JSON at this state's time, with its live estimate."""
        return record.public(self.clock_t, self.estimates.get(record.id))


Listener = Callable[[CycleState], None]


class Listeners:
    """Whom a loop (or the loop process's parent side) calls with every cycle's state."""

    def __init__(self) -> None:
        self._listeners: list[Listener] = []

    def add_listener(self, fn: Listener) -> None:
        """``fn(state)`` after every cycle, on the publishing thread: cheap, never blocking."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Listener) -> None:
        with contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    def tell(self, state: CycleState) -> None:
        for fn in self._listeners:
            try:
                fn(state)
            except Exception:
                log.exception("cycle listener %r failed", fn)
