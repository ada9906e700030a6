"""How a task moves through its life inside the arbiter: expansion and endings.

:class:`Lifecycle` is the part of :class:`~app.arbiter.arbiter.Arbiter` that walks goal
trees: :meth:`~Lifecycle._expand` finds the behaviors that bid under a goal this cycle
(completing achieved goals, latching parallel children; a behavior whose prerequisites are
not achieved does not bid, they bid instead) and :meth:`~Lifecycle._finish` ends a goal
(reports it, releases its resources, calls ``retired``, drops a finished task's state).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

from app.arbiter.behavior import Behavior
from app.arbiter.bid_table import Owner
from app.arbiter.bidder_groups import BidderGroup
from app.arbiter.decision import Mutex
from app.arbiter.events import Event, EventKind
from app.arbiter.goal import DeadlineReading, Goal, GoalStatus, ParallelBehavior


class Lifecycle:
    """Goal expansion and endings; the arbiter's state they touch is declared here."""

    mutexes: dict[str, Mutex]
    _holders: dict[str, Owner | None]
    _general: dict[str, Goal]
    _group_of: dict[str, BidderGroup]
    _ended: list[str]
    """Tasks finished since the last ``remove_finished``."""

    def _expand(
        self,
        task: Goal,
        goal: Goal,
        snapshot: Any,
        now: float,
        events: list[Event],
        hold: bool = False,
    ) -> list[tuple[Goal, Behavior]]:
        """Bidding leaves under ``goal``, completing achieved goals on the way; ``hold``:
        a non-latching parallel child, which bids on until all its siblings are done too."""
        if goal.status.finished:
            return []
        for b in goal.behaviors:
            if isinstance(b, ParallelBehavior) and b.latch:
                for child in b.children:
                    if not child.status.finished and child.achieved(snapshot, now):
                        self._finish(child, GoalStatus.COMPLETED, now, events, task=task)
                        b.done_children.add(child.id)
        if not hold and goal.achieved(snapshot, now):
            self._finish(goal, GoalStatus.COMPLETED, now, events, task=task)
            return []
        leaves: list[tuple[Goal, Behavior]] = []
        for b in goal.behaviors:
            if isinstance(b, ParallelBehavior):
                for child in b.children:
                    if not (b.latch and child.id in b.done_children):
                        leaves.extend(
                            self._expand(task, child, snapshot, now, events, hold=not b.latch)
                        )
                continue
            unmet = [p for p in b.prerequisites if p.status is not GoalStatus.COMPLETED]
            for pre in unmet:
                if pre.parent is None:
                    pre.parent = goal
                leaves.extend(self._expand(task, pre, snapshot, now, events))
            if all(p.status is GoalStatus.COMPLETED for p in unmet):
                leaves.append((goal, b))  # prerequisites met (maybe just now): it bids
        if goal is not task and goal.status is GoalStatus.QUEUED and leaves:
            goal.status = GoalStatus.ACTIVE
        return leaves

    def _guarded(self, task: Goal, call: Callable[[], Any], now: float, events: list[Event]) -> Any:
        """``call()``; when it raises, ``task`` fails (and the result is ``None``)."""
        try:
            return call()
        except Exception as exc:  # a behavior's bug fails its task, not the loop
            detail = f"{type(exc).__name__}: {exc}"
            self._finish(task, GoalStatus.FAILED, now, events, detail=detail)
            return None

    def _miss(self, task: Goal, estimate: float, now: float, events: list[Event]) -> None:
        tc, _ = task.effective_time()
        assert tc is not None
        when = f"deadline {tc.deadline:.1f} (now {now:.1f})"
        fits = f"estimate {estimate:.1f} s does not fit before {when}"
        detail = fits if tc.reading is DeadlineReading.FINISH else f"not started by {when}"
        self._finish(task, GoalStatus.MISSED, now, events, detail=detail)

    def _finish(
        self,
        goal: Goal,
        status: GoalStatus,
        now: float,
        events: list[Event],
        *,
        detail: str | None = None,
        task: Goal | None = None,
    ) -> None:
        if goal.status.finished:
            return
        goal.status = status
        goal.finished_at = now
        if status is GoalStatus.FAILED:
            goal.error = detail
        root = task or goal.root()
        if goal is not root and status is GoalStatus.COMPLETED:
            detail = "sub-goal"
        events.append(Event(EventKind(status.value), root.id, now, goal=goal.id, detail=detail))
        for leaf_goal, b in all_leaves(goal):
            if leaf_goal.status.finished and leaf_goal is not goal:
                continue  # retired when its own goal ended
            for resource, held in self._holders.items():
                if held is not None and held.behavior is b:
                    self._holders[resource] = None
                    self.mutexes[resource].release(b.id)
            b.winning = False
            with contextlib.suppress(Exception):  # it is over anyway; the step goes on
                b.retired(status, now)
        for sub in all_goals(goal)[1:]:
            if not sub.status.finished:
                sub.status = status
                sub.finished_at = now
        if goal is root:
            self._ended.append(goal.id)
            self._general.pop(goal.id, None)
            group = self._group_of.pop(goal.id, None)
            if group is not None:
                group.discard(goal.id)
        if status is GoalStatus.FAILED and goal is not root:
            self._finish(root, GoalStatus.FAILED, now, events, detail=detail)


def all_goals(goal: Goal) -> list[Goal]:
    """``goal`` and every goal under it (parallel children, prerequisites), depth first."""
    out: list[Goal] = [goal]
    for b in goal.behaviors:
        if isinstance(b, ParallelBehavior):
            for child in b.children:
                out.extend(all_goals(child))
        else:
            for pre in b.prerequisites:
                out.extend(all_goals(pre))
    return out


def all_leaves(goal: Goal) -> list[tuple[Goal, Behavior]]:
    """Every behavior under ``goal`` with the goal that owns it."""
    return [(g, b) for g in all_goals(goal) for b in g.behaviors if isinstance(b, Behavior)]
