"""The arbiter: every mutex, every goal, one pure ``step(snapshot, now)`` per control cycle.

Between any two steps, tasks (top-level goals) can be added and cancelled (paper eq. 2):
:meth:`Arbiter.add` and :meth:`Arbiter.cancel` queue the change and the next step applies
it before any bid, so a new task bids in the very next cycle and a cancelled one is gone.

A step:

1. applies queued adds and cancels;
2. walks every unfinished task: marks achieved goals completed, expands parallel abstract
   behaviors and behavior chains (a behavior whose prerequisite goals are not achieved does
   not bid; its prerequisites bid instead), and collects offers;
3. applies the time constraints: a critical task whose estimate no longer fits before its
   deadline is dropped as ``missed`` under the drop policy;
4. runs one auction per resource (behavior sets per resource are disjoint, eq. 1), calls
   the lifecycle hooks of winners and losers and asks each winner for its command.

An exception raised by a behavior fails its task (the error is in the ``failed`` event)
and the step goes on with everything else.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from app.arbiter.auction import Bid
from app.arbiter.behavior import Behavior, Offer, Retirement
from app.arbiter.events import AuctionRecord, BidRecord, Event, EventKind
from app.arbiter.goal import DeadlineReading, Goal, GoalStatus, ParallelBehavior
from app.arbiter.mutex import Mutex

_RETIREMENT = {
    GoalStatus.COMPLETED: Retirement.COMPLETED,
    GoalStatus.MISSED: Retirement.MISSED,
    GoalStatus.CANCELLED: Retirement.CANCELLED,
    GoalStatus.FAILED: Retirement.FAILED,
}


@dataclass(slots=True)
class StepResult:
    """What one control cycle decided."""

    commands: dict[str, Any]
    """One command per resource; ``None`` where nothing holds it (idle / stop)."""
    events: list[Event]
    auctions: dict[str, AuctionRecord]
    """Per resource: every bid with metrics, contributions and level, and the winner."""
    holders: dict[str, tuple[str, str] | None] = field(default_factory=dict)
    """Per resource: (task id, behavior id) of the winner, or ``None``."""


@dataclass(slots=True)
class _Entry:
    task: Goal
    leaf: Goal
    behavior: Behavior
    offer: Offer


class Arbiter:
    """Owns the tasks and one :class:`Mutex` per resource. Pure: ``now`` is passed in."""

    def __init__(self, resources: Iterable[str] = ("drive", "camera", "gripper")) -> None:
        self.mutexes: dict[str, Mutex] = {r: Mutex(r) for r in resources}
        if not self.mutexes:
            raise ValueError("an arbiter needs at least one resource")
        self.tasks: dict[str, Goal] = {}
        self._behaviors: dict[str, tuple[Goal, Behavior]] = {}
        self._pending_add: list[Goal] = []
        self._pending_cancel: list[str] = []
        self._holders: dict[str, tuple[Goal, Behavior] | None] = dict.fromkeys(self.mutexes)

    # -- changes between cycles -----------------------------------------------------------
    def add(self, task: Goal) -> None:
        """Queue ``task`` to join the auctions on the next step.

        Raises ``ValueError`` if an id is already in use or a behavior needs a resource this
        arbiter does not have.
        """
        if task.id in self.tasks or any(t.id == task.id for t in self._pending_add):
            raise ValueError(f"task id {task.id!r} is already in use")
        ids = set(self._behaviors) | {
            b.id for t in self._pending_add for _, b in _all_leaves(t)
        }
        for _, b in _all_leaves(task):
            if b.resource not in self.mutexes:
                raise ValueError(
                    f"task {task.id!r}: behavior {b.id!r} needs resource {b.resource!r}, "
                    f"which this robot lacks (it has {sorted(self.mutexes)})"
                )
            if b.id in ids:
                raise ValueError(f"task {task.id!r}: behavior id {b.id!r} is already in use")
            ids.add(b.id)
        self._pending_add.append(task)

    def cancel(self, task_id: str) -> bool:
        """Queue cancellation of ``task_id``; it stops bidding on the next step.

        Returns ``False`` when no such unfinished task exists.
        """
        task = self.tasks.get(task_id)
        pending = any(t.id == task_id for t in self._pending_add)
        if not pending and (task is None or task.status.finished):
            return False
        self._pending_cancel.append(task_id)
        return True

    def remove_finished(self) -> list[str]:
        """Forget finished tasks (the runtime keeps their record); returns their ids."""
        gone = [tid for tid, t in self.tasks.items() if t.status.finished]
        for tid in gone:
            task = self.tasks.pop(tid)
            for _, b in _all_leaves(task):
                self._behaviors.pop(b.id, None)
        return gone

    @property
    def resources(self) -> list[str]:
        return list(self.mutexes)

    def unfinished(self) -> list[Goal]:
        return [t for t in self.tasks.values() if not t.status.finished]

    # -- the cycle ------------------------------------------------------------------------
    def step(self, snapshot: Any, now: float) -> StepResult:
        events: list[Event] = []
        self._apply_pending(now, events)

        entries: list[_Entry] = []
        for task in list(self.tasks.values()):
            if task.status.finished:
                continue
            try:
                entries.extend(self._collect(task, snapshot, now, events))
            except Exception as exc:  # a behavior's bug fails its task, not the loop
                self._finish(task, GoalStatus.FAILED, now, events, detail=_describe(exc))

        per_resource: dict[str, list[_Entry]] = {r: [] for r in self.mutexes}
        for e in entries:
            if not e.task.status.finished:
                per_resource[e.behavior.resource].append(e)

        commands: dict[str, Any] = {}
        auctions: dict[str, AuctionRecord] = {}
        holders: dict[str, tuple[str, str] | None] = {}
        for resource, mutex in self.mutexes.items():
            rentries = [e for e in per_resource[resource] if not e.task.status.finished]
            record, command = self._run_mutex(resource, mutex, rentries, snapshot, now, events)
            auctions[resource] = record
            commands[resource] = command
            held = self._holders[resource]
            holders[resource] = (held[0].id, held[1].id) if held else None
        return StepResult(commands=commands, events=events, auctions=auctions, holders=holders)

    # -- internals ------------------------------------------------------------------------
    def _apply_pending(self, now: float, events: list[Event]) -> None:
        for task in self._pending_add:
            self.tasks[task.id] = task
            if task.start is None:
                task.start = now
            for goal, b in _all_leaves(task):
                self._behaviors[b.id] = (task, b)
                if goal.start is None:
                    goal.start = task.start
            for sub in _all_goals(task):
                if sub.start is None:
                    sub.start = task.start
                for b in sub.behaviors:
                    if isinstance(b, Behavior):
                        for pre in b.prerequisites:
                            if pre.parent is None:
                                pre.parent = sub
        self._pending_add.clear()
        for tid in self._pending_cancel:
            task = self.tasks.get(tid)
            if task is not None and not task.status.finished:
                self._finish(task, GoalStatus.CANCELLED, now, events)
        self._pending_cancel.clear()

    def _collect(self, task: Goal, snapshot: Any, now: float, events: list[Event]) -> list[_Entry]:
        leaves = self._expand(task, task, snapshot, now, events)
        if task.status.finished:
            return []
        entries: list[_Entry] = []
        for leaf, b in leaves:
            offer = b.offer(snapshot, now)
            if offer is not None:
                entries.append(_Entry(task, leaf, b, offer))

        tc, _ = task.effective_time()
        offered = [e.offer.time_left for e in entries]
        estimate = task.estimate(snapshot, now, offered)
        task.last_estimate = estimate
        if tc is not None and tc.droppable:
            if tc.reading is DeadlineReading.FINISH:
                late = now + estimate > tc.deadline
            else:
                late = not task.ever_won and now > tc.deadline
            if late:
                self._finish(
                    task,
                    GoalStatus.MISSED,
                    now,
                    events,
                    detail=f"estimate {estimate:.1f} s does not fit before deadline "
                    f"{tc.deadline:.1f} (now {now:.1f})",
                )
                return []
        if entries and task.status is GoalStatus.QUEUED:
            task.status = GoalStatus.ACTIVE
            events.append(Event(EventKind.ACTIVE, task.id, now, goal=task.id))
        return entries

    def _expand(
        self, task: Goal, goal: Goal, snapshot: Any, now: float, events: list[Event]
    ) -> list[tuple[Goal, Behavior]]:
        """Bidding leaves under ``goal``; marks achieved goals completed on the way."""
        if goal.status.finished:
            return []
        for b in goal.behaviors:
            if isinstance(b, ParallelBehavior) and b.latch:
                for child in b.children:
                    if not child.status.finished and child.achieved(snapshot, now):
                        self._finish(child, GoalStatus.COMPLETED, now, events, task=task)
                        b.done_children.add(child.id)
        if goal.achieved(snapshot, now):
            self._finish(goal, GoalStatus.COMPLETED, now, events, task=task)
            return []
        leaves: list[tuple[Goal, Behavior]] = []
        for b in goal.behaviors:
            if isinstance(b, ParallelBehavior):
                for child in b.children:
                    if b.child_active(child):
                        leaves.extend(self._expand(task, child, snapshot, now, events))
                continue
            unmet = [p for p in b.prerequisites if p.status is not GoalStatus.COMPLETED]
            if not unmet:
                leaves.append((goal, b))
                continue
            for pre in unmet:
                if pre.parent is None:
                    pre.parent = goal
                leaves.extend(self._expand(task, pre, snapshot, now, events))
        if goal is not task and goal.status is GoalStatus.QUEUED and leaves:
            goal.status = GoalStatus.ACTIVE
        return leaves

    def _run_mutex(
        self,
        resource: str,
        mutex: Mutex,
        entries: Sequence[_Entry],
        snapshot: Any,
        now: float,
        events: list[Event],
    ) -> tuple[AuctionRecord, Any]:
        bids = []
        for e in entries:
            tc, start = e.leaf.effective_time()
            by_start = tc is not None and tc.reading is DeadlineReading.START
            bids.append(
                Bid(
                    behavior=e.behavior.id,
                    metrics=e.offer.metrics,
                    deadline=tc.deadline if tc is not None else None,
                    time_left=0.0 if by_start else e.offer.time_left,
                    start=start,
                )
            )
        try:
            result = mutex.award(bids, now)
        except ValueError as exc:
            # A malformed bid fails the task that made it; the others re-run the round.
            bad = [e for e in entries if e.behavior.id in str(exc)]
            for e in bad or entries:
                self._finish(e.task, GoalStatus.FAILED, now, events, detail=str(exc))
            keep = [e for e in entries if not e.task.status.finished]
            return self._run_mutex(resource, mutex, keep, snapshot, now, events)

        by_id = {e.behavior.id: e for e in entries}
        previous = self._holders[resource]
        winner = by_id.get(result.winner) if result.winner is not None else None
        if previous is not None and (winner is None or previous[1] is not winner.behavior):
            prev_task, prev_b = previous
            prev_b.winning = False
            if not prev_task.status.finished:
                prev_b.preempted(now)
                events.append(
                    Event(EventKind.LOST, prev_task.id, now, behavior=prev_b.id, resource=resource)
                )
            self._holders[resource] = None
        command: Any = None
        if winner is not None:
            if self._holders[resource] is None:
                winner.behavior.winning = True
                winner.behavior.awarded(now)
                winner.task.ever_won = True
                self._holders[resource] = (winner.task, winner.behavior)
                events.append(
                    Event(
                        EventKind.WON,
                        winner.task.id,
                        now,
                        goal=winner.leaf.id,
                        behavior=winner.behavior.id,
                        resource=resource,
                    )
                )
            try:
                command = winner.behavior.command(snapshot, now)
            except Exception as exc:
                self._finish(winner.task, GoalStatus.FAILED, now, events, detail=_describe(exc))
                command = None
        records = [
            BidRecord(
                behavior=e.behavior.id,
                task=e.task.id,
                kind=e.behavior.kind,
                metrics=tuple(e.offer.metrics),
                contributions=result.contributions.get(e.behavior.id, {}),
                level=result.levels.get(e.behavior.id, 0.0),
                deadline=b.deadline,
                time_left=e.offer.time_left,
            )
            for e, b in zip(entries, bids, strict=True)
        ]
        holder = self._holders[resource]
        record = AuctionRecord(
            resource=resource,
            t=now,
            winner=holder[1].id if holder else None,
            winner_task=holder[0].id if holder else None,
            bids=records,
        )
        return record, command if holder else None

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
        if goal is root or status is not GoalStatus.COMPLETED:
            kind = EventKind(status.value)
            events.append(Event(kind, root.id, now, goal=goal.id, detail=detail))
        else:
            events.append(Event(EventKind.COMPLETED, root.id, now, goal=goal.id, detail="sub-goal"))
        why = _RETIREMENT[status]
        for leaf_goal, b in _all_leaves(goal):
            if leaf_goal.status.finished and leaf_goal is not goal:
                continue
            for resource, held in self._holders.items():
                if held is not None and held[1] is b:
                    self._holders[resource] = None
                    self.mutexes[resource].release(b.id)
            b.winning = False
            b.retired(why, now)
        if goal is root:
            for sub in _all_goals(goal):
                if not sub.status.finished:
                    sub.status = status
                    sub.finished_at = now


def _all_goals(goal: Goal) -> list[Goal]:
    """``goal`` and every goal under it (parallel children, prerequisites), depth first."""
    out: list[Goal] = [goal]
    for b in goal.behaviors:
        if isinstance(b, ParallelBehavior):
            for child in b.children:
                out.extend(_all_goals(child))
        else:
            for pre in b.prerequisites:
                out.extend(_all_goals(pre))
    return out


def _all_leaves(goal: Goal) -> list[tuple[Goal, Behavior]]:
    out: list[tuple[Goal, Behavior]] = []
    for g in _all_goals(goal):
        for b in g.behaviors:
            if isinstance(b, Behavior):
                out.append((g, b))
    return out


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"
