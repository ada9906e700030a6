"""Goals, time constraints and the parallel abstract behavior (paper section 3.2).

A :class:`Goal` represents a task (or subtask). It spawns one or more behaviors; when it
has several on the same resource they are alternatives and the auction chooses among them.
A goal is achieved when its ``achieved`` predicate holds in the snapshot, by default when
any of its behaviors reports :meth:`~app.arbiter.behavior.Behavior.done`.

A :class:`ParallelBehavior` is the abstract behavior for tasks that need several resources:
its children are goal/behavior pairs on separate resources that run at the same time and
never compete; the parent goal is achieved when all children are.

A :class:`TimeConstraint` carries a task's deadline, whether it is ``critical`` or
``preferred``, what to do once it cannot be met (``drop`` or ``escalate``), and whether the
deadline reads as "finish by" (phase 3) or "start by" (phase 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy.typing as npt

from app.arbiter.behavior import Behavior


class Constraint(StrEnum):
    """How much a deadline matters."""

    CRITICAL = "critical"
    """Must be met; once infeasible the late policy applies."""
    PREFERRED = "preferred"
    """Nice to meet; never dropped, finishes late when it must."""


class LatePolicy(StrEnum):
    """What a critical task does once its estimate no longer fits before its deadline."""

    DROP = "drop"
    """Paper phase 3: end as ``missed`` at once and stop bidding."""
    ESCALATE = "escalate"
    """Paper phase 2: keep bidding; the temporal term grows past 1."""


class DeadlineReading(StrEnum):
    """What the deadline bounds."""

    FINISH = "finish"
    """Done by the deadline; the temporal term uses the estimated time to finish."""
    START = "start"
    """Paper phase 2: started by the deadline; the temporal term ignores the estimate."""


@dataclass(frozen=True, slots=True)
class TimeConstraint:
    deadline: float
    constraint: Constraint = Constraint.CRITICAL
    late_policy: LatePolicy = LatePolicy.DROP
    reading: DeadlineReading = DeadlineReading.FINISH

    def __post_init__(self) -> None:
        if not math.isfinite(self.deadline):
            raise ValueError(f"deadline is {self.deadline!r}, not a finite number")

    @property
    def droppable(self) -> bool:
        return self.constraint is Constraint.CRITICAL and self.late_policy is LatePolicy.DROP

    def late(self, now: float, estimate: float, ever_won: bool) -> bool:
        """Whether the drop policy ends the task now (see :func:`late`)."""
        return bool(
            late(
                now,
                estimate,
                self.deadline,
                droppable=self.droppable,
                by_start=self.reading is DeadlineReading.START,
                ever_won=ever_won,
            )
        )


def late(
    now: float,
    estimate: npt.ArrayLike,
    deadline: npt.ArrayLike,
    *,
    droppable: npt.ArrayLike,
    by_start: npt.ArrayLike,
    ever_won: npt.ArrayLike,
) -> Any:
    """The late rule, for one task (plain numbers and bools) or for columns of them.

    A droppable task (critical, drop policy) is late under the "finish by" reading when
    ``now + estimate > deadline``, under "start by" once ``now > deadline`` before it ever
    won a resource. A NaN deadline (none) is never late. Written with operators only
    (``x ^ True`` is "not x"), so one task costs no numpy call.
    """
    finish = (by_start ^ True) & (now + estimate > deadline)  # type: ignore[operator]
    start = by_start & (ever_won ^ True) & (now > deadline)  # type: ignore[operator]
    return droppable & (finish | start)


class GoalStatus(StrEnum):
    """Lifecycle of a goal (and of the task it represents)."""

    QUEUED = "queued"
    """Accepted, not bidding yet (prerequisites unmet, or nothing to bid with)."""
    ACTIVE = "active"
    """At least one of its behaviors bids."""
    COMPLETED = "completed"
    MISSED = "missed"
    CANCELLED = "cancelled"
    FAILED = "failed"

    @property
    def finished(self) -> bool:
        return self is not GoalStatus.QUEUED and self is not GoalStatus.ACTIVE


class Goal:
    """A task or subtask and the behaviors it spawned.

    ``start`` is when it was requested (the ``EarliestST`` of eq. 7 draws on it); ``time``
    its time constraint, inherited by every behavior under it. ``estimate``, when given,
    overrides the default time-to-finish (the largest of its behaviors' estimates, by
    default the ``time_left`` they offered).
    """

    def __init__(
        self,
        id: str,
        behaviors: Sequence[Behavior | ParallelBehavior] = (),
        *,
        label: str | None = None,
        achieved: Callable[[Any, float], bool] | None = None,
        time: TimeConstraint | None = None,
        start: float | None = None,
        estimate: Callable[[Any, float], float] | None = None,
        meta: dict[str, Any] | None = None,
    ) -> None:
        if not behaviors:
            raise ValueError(f"goal {id!r} spawns no behavior")
        self.id = id
        self.label = label or id
        self.behaviors: tuple[Behavior | ParallelBehavior, ...] = tuple(behaviors)
        self._achieved = achieved
        self.time = time
        self.start = start
        self._estimate = estimate
        self.meta: dict[str, Any] = dict(meta or {})
        self.status = GoalStatus.QUEUED
        self.parent: Goal | None = None
        self.ever_won = False
        self.finished_at: float | None = None
        self.error: str | None = None
        self._last_estimate: float | None = None
        self.estimate_source: Callable[[str], float | None] | None = None
        """Set by the arbiter for batch-group tasks: reads the estimate from its columns."""
        for b in self.behaviors:
            if isinstance(b, ParallelBehavior):
                for child in b.children:
                    child.parent = self

    # -- structure ----------------------------------------------------------------------
    def leaves(self) -> Iterator[tuple[Goal, Behavior]]:
        """Every bidding behavior under this goal with the goal that owns it."""
        for b in self.behaviors:
            if isinstance(b, ParallelBehavior):
                for child in b.children:
                    yield from child.leaves()
            else:
                yield self, b

    def subgoals(self) -> Iterator[Goal]:
        """Prerequisite goals declared by behaviors anywhere under this goal."""
        for _, b in self.leaves():
            yield from b.prerequisites

    def root(self) -> Goal:
        g = self
        while g.parent is not None:
            g = g.parent
        return g

    def effective_time(self) -> tuple[TimeConstraint | None, float | None]:
        """The constraint that applies here (own, else the nearest ancestor's) and its start."""
        g: Goal | None = self
        while g is not None:
            if g.time is not None:
                return g.time, g.start
            g = g.parent
        return None, None

    @property
    def last_estimate(self) -> float | None:
        """The estimated seconds to finish computed in the latest step (``None``: not yet)."""
        if self.estimate_source is not None:
            value = self.estimate_source(self.id)
            if value is not None:
                return value
        return self._last_estimate

    @last_estimate.setter
    def last_estimate(self, value: float | None) -> None:
        self.estimate_source = None
        self._last_estimate = value

    # -- state --------------------------------------------------------------------------
    def achieved(self, snapshot: Any, now: float) -> bool:
        if self._achieved is not None:
            return self._achieved(snapshot, now)
        for b in self.behaviors:
            if isinstance(b, ParallelBehavior):
                if b.achieved(snapshot, now):
                    return True
            elif b.done(snapshot, now):
                return True
        return False

    def estimate(
        self, snapshot: Any, now: float, leaves: Sequence[tuple[Behavior, float | None]]
    ) -> float:
        """Seconds to finish (what the late rule judges): the given ``estimate``, else the
        largest of the behaviors' own (:meth:`Behavior.estimate`; ``leaves`` pairs each
        bidding-eligible behavior with the ``time_left`` it offered, ``None``: no offer)."""
        if self._estimate is not None:
            return self._estimate(snapshot, now)
        return max((b.estimate(snapshot, now, t) for b, t in leaves), default=0.0)

    def __repr__(self) -> str:
        return f"<Goal {self.id} {self.status.value}>"


class ParallelBehavior:
    """Abstract behavior: child goal/behavior pairs on separate resources, run at once.

    With ``latch`` (default) a child that reaches its goal stops bidding and stays done; the
    parent is achieved when every child has been. Without it, every child's goal state must
    hold in the same cycle (centring camera and base on a blob), and children keep bidding
    until then.
    """

    def __init__(self, id: str, children: Sequence[Goal], *, latch: bool = True) -> None:
        if not children:
            raise ValueError(f"parallel behavior {id!r} needs at least one child goal")
        seen: dict[str, str] = {}
        for child in children:
            for _, b in child.leaves():
                other = seen.get(b.resource)
                if other is not None and other != child.id:
                    raise ValueError(
                        f"parallel behavior {id!r}: children {other!r} and {child.id!r} both "
                        f"need resource {b.resource!r}; children must use separate resources"
                    )
                seen[b.resource] = child.id
        self.id = id
        self.children: tuple[Goal, ...] = tuple(children)
        self.latch = latch
        self.done_children: set[str] = set()

    def child_active(self, child: Goal) -> bool:
        return not (self.latch and child.id in self.done_children)

    def update(self, snapshot: Any, now: float) -> None:
        if self.latch:
            for child in self.children:
                if child.id not in self.done_children and child.achieved(snapshot, now):
                    self.done_children.add(child.id)

    def achieved(self, snapshot: Any, now: float) -> bool:
        if self.latch:
            self.update(snapshot, now)
            return len(self.done_children) == len(self.children)
        return all(child.achieved(snapshot, now) for child in self.children)

    def __repr__(self) -> str:
        return f"<ParallelBehavior {self.id} {[c.id for c in self.children]}>"
