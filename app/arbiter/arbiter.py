"""The arbiter: every mutex, every goal, one pure ``step(snapshot, now)`` per control cycle.

Tasks are added and cancelled between steps (paper eq. 2). A step walks every unfinished
task (completing achieved goals; a behavior whose prerequisites are not achieved does not
bid, they bid instead), collects offers, drops critical tasks whose estimate no longer fits
(the late rule), and runs one round per resource (eq. 1): the offers become one bid table
(:mod:`~app.arbiter.bid_table`), the mutex decides it (:mod:`~app.arbiter.decision`), the
holder gives its command. Tasks whose behavior bids in columns form bidder groups
(:mod:`~app.arbiter.bidder_groups`). A behavior that raises fails its own task, not the step.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import numbers
from collections.abc import Callable, Iterable
from typing import Any

from app.arbiter.behavior import Behavior, Offer
from app.arbiter.bid_table import BidTable, Owner, merge, offers_table
from app.arbiter.bidder_groups import BidderGroup, batchable
from app.arbiter.decision import Mutex
from app.arbiter.goal import DeadlineReading, Goal, GoalStatus, ParallelBehavior, finite_estimates
from app.arbiter.step_report import AuctionRecord, BestBids, Event, EventKind, LazyBids, StepResult

#: An offer made one by one: who made it, the offer, its task's order key.
Entry = tuple[Owner, Offer, int]


class Arbiter:
    """Owns the tasks and one :class:`Mutex` per resource. Pure: ``now`` is passed in."""

    def __init__(self, resources: Iterable[str] = ("drive", "camera", "gripper")) -> None:
        self.mutexes: dict[str, Mutex] = {r: Mutex(r) for r in resources}
        if not self.mutexes:
            raise ValueError("an arbiter needs at least one resource")
        self.tasks: dict[str, Goal] = {}
        self._behavior_ids: set[str] = set()  # of every task added and not yet removed
        self._pending_add: dict[str, Goal] = {}  # to join on the next step, in order
        self._pending_cancel: list[str] = []
        self._holders: dict[str, Owner | None] = dict.fromkeys(self.mutexes)
        self._general: dict[str, Goal] = {}  # tasks that bid one by one
        self._groups: dict[tuple[type[Behavior], str], BidderGroup] = {}
        self._group_of: dict[str, BidderGroup] = {}
        self._ended: list[str] = []  # tasks finished since the last remove_finished
        self._seq: dict[str, int] = {}
        self._next_seq = itertools.count()

    def add(self, task: Goal) -> None:
        """Queue ``task`` for the next step; ``ValueError`` for an id in use or a resource
        this arbiter lacks."""
        if task.id in self.tasks or task.id in self._pending_add:
            raise ValueError(f"task id {task.id!r} is already in use")
        ids: set[str] = set()
        for _, b in task.leaves():
            if b.resource not in self.mutexes:
                raise ValueError(
                    f"task {task.id!r}: behavior {b.id!r} needs resource {b.resource!r}, "
                    f"which this robot lacks (it has {sorted(self.mutexes)})"
                )
            if b.id in ids or b.id in self._behavior_ids:
                raise ValueError(f"task {task.id!r}: behavior id {b.id!r} is already in use")
            ids.add(b.id)
        self._behavior_ids |= ids
        self._pending_add[task.id] = task

    def cancel(self, task_id: str) -> bool:
        """Queue cancellation of ``task_id`` for the next step (``False``: no such task)."""
        task = self.tasks.get(task_id)
        if task_id not in self._pending_add and (task is None or task.status.finished):
            return False
        self._pending_cancel.append(task_id)
        return True

    def remove_finished(self) -> list[str]:
        """Forget finished tasks (the runtime keeps their record); returns their ids."""
        gone, self._ended = self._ended, []  # a task ends once (_finish skips a finished one)
        for tid in gone:
            del self._seq[tid]
            self._behavior_ids.difference_update(b.id for _, b in self.tasks.pop(tid).leaves())
        return gone

    def unfinished(self) -> list[Goal]:
        if not self._ended:  # tasks end only through _finish: none since remove_finished
            return list(self.tasks.values())
        return [t for t in self.tasks.values() if not t.status.finished]

    def estimates(self) -> dict[str, float]:
        """Task id -> latest finite estimated seconds to finish, every unfinished task."""
        out = finite_estimates(self._general.values())
        for group in self._groups.values():
            out.update(group.estimates())
        return out

    def step(self, snapshot: Any, now: float) -> StepResult:
        if not isinstance(now, numbers.Real) or not math.isfinite(now):
            raise ValueError(f"step: now is {now!r}, not a finite number of seconds")
        events: list[Event] = []
        self._apply_pending(now, events)
        entries: list[Entry] = []
        tables: list[tuple[str, BidTable]] = []
        mark = len(events)
        for task in list(self._general.values()):
            entries += self._offers(task, snapshot, now, events)
        for group in list(self._groups.values()):
            more, table = self._collect_group(group, snapshot, now, events)
            entries += more
            tables += [] if table is None else [(group.resource, table)]
        events[mark:] = sorted(events[mark:], key=lambda e: self._seq[e.task])  # as the bids are
        out = StepResult({}, events, {})
        for resource in self.mutexes:
            mine = [e for e in entries if e[0].behavior.resource == resource]
            live = [e for e in mine if not e[0].task.status.finished]  # an earlier round may end it
            one_by_one = offers_table(
                live, lambda o, why: self._finish(o.task, GoalStatus.FAILED, now, events, why)
            )
            parts = [t for r, t in tables if r == resource]
            parts = parts if one_by_one is None else [one_by_one, *parts]
            table = merge(parts) if parts else None
            out.auctions[resource], out.commands[resource] = self._settle(
                resource, table, snapshot, now, events
            )
        return out

    def _apply_pending(self, now: float, events: list[Event]) -> None:
        for task in self._pending_add.values():
            self.tasks[task.id] = task
            self._seq[task.id] = next(self._next_seq)
            if task.start is None:
                task.start = now
            for sub in task.goals():
                if sub.start is None:
                    sub.start = task.start
            member = batchable(task)
            if member is None:
                self._general[task.id] = task
                continue
            key = (type(member), member.resource)
            group = self._groups.get(key) or self._groups.setdefault(key, BidderGroup(*key))
            group.add(task, self._seq[task.id])
            self._group_of[task.id] = group
        self._pending_add.clear()
        for tid in self._pending_cancel:  # queued unfinished: only remove_finished drops tasks
            self._finish(self.tasks[tid], GoalStatus.CANCELLED, now, events)
        self._pending_cancel.clear()

    def _offers(self, task: Goal, snapshot: Any, now: float, events: list[Event]) -> list[Entry]:
        """The offers of ``task``'s bidding behaviors (none when it ended, is late or raised)."""
        got = self._guarded(task, lambda: self._collect(task, snapshot, now, events), now, events)
        return got or []

    def _collect(self, task: Goal, snapshot: Any, now: float, events: list[Event]) -> list[Entry]:
        leaves = self._expand(task, snapshot, now, events, False)
        if task.status.finished:
            return []
        key = self._seq[task.id]
        entries: list[Entry] = []
        offered: list[tuple[Behavior, float | None]] = []
        for leaf, b in leaves:
            offer = b.offer(snapshot, now)
            offered.append((b, None if offer is None else offer.time_left))
            if offer is not None:
                entries.append((Owner(task, leaf, b), offer, key))
        tc, _ = task.effective_time()
        estimate = task.last_estimate = task.estimate(snapshot, now, offered)
        if tc is not None and tc.late(now, estimate, task.ever_won):
            self._miss(task, estimate, now, events)
            return []
        if entries and task.status is GoalStatus.QUEUED:
            task.status = GoalStatus.ACTIVE
            events.append(Event(EventKind.ACTIVE, task.id, now, goal=task.id))
        return entries

    def _collect_group(
        self, group: BidderGroup, snapshot: Any, now: float, events: list[Event]
    ) -> tuple[list[Entry], BidTable | None]:
        """Report what ``group`` collected and give its table, or (when it cannot bid in
        columns) its tasks' offers one by one."""
        got = group.collect(snapshot, now)
        if got is not None and got.completed:  # they leave the group, which collects again
            for o in got.completed:
                self._finish(o.task, GoalStatus.COMPLETED, now, events)
            got = group.collect(snapshot, now)
        if got is None or got.completed:  # (done again on the same snapshot: ask one by one)
            members = [self.tasks[tid] for tid in group.members]
            return [e for t in members for e in self._offers(t, snapshot, now, events)], None
        for o, estimate in got.missed:
            self._miss(o.task, estimate, now, events)
        for o, message in got.invalid:
            self._finish(o.task, GoalStatus.FAILED, now, events, why=message)
        for o in got.activated:
            o.task.status = GoalStatus.ACTIVE
            events.append(Event(EventKind.ACTIVE, o.task.id, now, goal=o.task.id))
        return [], got.table

    def _settle(
        self, resource: str, table: BidTable | None, snapshot: Any, now: float, events: list[Event]
    ) -> tuple[AuctionRecord, Any]:
        """Decide ``resource``'s round; the loser and the winner hear of it, the holder commands."""
        round_input, outcome, w = None, None, None
        held = self._holders[resource]
        if table is not None:
            incumbent = None if held is None else held.behavior.id
            round_input, outcome = self.mutexes[resource].decide(table, now, incumbent)
            w = None if outcome.index is None else table.owners[outcome.index]
        if held is not None and (w is None or held.behavior is not w.behavior):
            b = held.behavior
            self._holders[resource] = None  # (a holder's task is unfinished: _finish releases)
            events.append(Event(EventKind.LOST, held.task.id, now, None, b.id, resource))
            self._guarded(held.task, lambda: b.preempted(now), now, events)
        command: Any = None
        if w is not None and not w.task.status.finished:
            if self._holders[resource] is None:
                self._holders[resource] = w
                w.task.ever_won = True
                group = self._group_of.get(w.task.id)
                if group is not None:
                    group.won(w.task.id)
                won = Event(EventKind.WON, w.task.id, now, w.leaf.id, w.behavior.id, resource)
                events.append(won)
                self._guarded(w.task, lambda: w.behavior.awarded(now), now, events)
            if self._holders[resource] is not None:
                command = self._guarded(
                    w.task, lambda: w.behavior.command(snapshot, now), now, events
                )
        held = self._holders[resource]
        winner, task = (held.behavior.id, held.task.id) if held else (None, None)
        bids = BestBids() if table is None or outcome is None else LazyBids(table, outcome)
        record = AuctionRecord(resource, now, winner, task, bids, len(bids), round_input, outcome)
        return record, command

    def _expand(
        self, goal: Goal, snapshot: Any, now: float, events: list[Event], hold: bool
    ) -> list[tuple[Goal, Behavior]]:
        """Bidding leaves under ``goal``, completing achieved goals on the way; ``hold``:
        a non-latching parallel child, which bids on until all its siblings are done too."""
        if goal.status.finished:
            return []
        for b in goal.behaviors:
            if isinstance(b, ParallelBehavior) and b.latch:
                for child in b.children:
                    if not child.status.finished and child.achieved(snapshot, now):
                        self._finish(child, GoalStatus.COMPLETED, now, events)
                        b.done_children.add(child.id)
        if not hold and goal.achieved(snapshot, now):
            self._finish(goal, GoalStatus.COMPLETED, now, events)
            return []
        leaves: list[tuple[Goal, Behavior]] = []
        for b in goal.behaviors:
            if isinstance(b, ParallelBehavior):
                for child in b.children:
                    if not (b.latch and child.id in b.done_children):
                        leaves += self._expand(child, snapshot, now, events, not b.latch)
                continue
            unmet = [p for p in b.prerequisites if p.status is not GoalStatus.COMPLETED]
            for pre in unmet:
                leaves += self._expand(pre, snapshot, now, events, False)
            if all(p.status is GoalStatus.COMPLETED for p in unmet):
                leaves.append((goal, b))  # prerequisites met (maybe just now): it bids
        if goal.parent is not None and goal.status is GoalStatus.QUEUED and leaves:
            goal.status = GoalStatus.ACTIVE
        return leaves

    def _guarded(self, task: Goal, call: Callable[[], Any], now: float, events: list[Event]) -> Any:
        try:
            return call()
        except Exception as exc:  # a behavior's bug fails its task, not the loop
            self._finish(task, GoalStatus.FAILED, now, events, f"{type(exc).__name__}: {exc}")
            return None

    def _miss(self, task: Goal, estimate: float, now: float, events: list[Event]) -> None:
        tc, _ = task.effective_time()
        assert tc is not None
        when = f"deadline {tc.deadline:.1f} (now {now:.1f})"
        fits = f"estimate {estimate:.1f} s does not fit before {when}"
        detail = fits if tc.reading is DeadlineReading.FINISH else f"not started by {when}"
        self._finish(task, GoalStatus.MISSED, now, events, detail)

    def _finish(
        self,
        goal: Goal,
        status: GoalStatus,
        now: float,
        events: list[Event],
        why: str | None = None,
    ) -> None:
        """End ``goal`` and the goals under it: report, release, retire; a failed sub-goal
        fails its task."""
        if goal.status.finished:
            return
        if status is GoalStatus.FAILED:
            goal.error = why
        root = goal.root()
        if goal is not root and status is GoalStatus.COMPLETED:
            why = "sub-goal"
        events.append(Event(EventKind(status.value), root.id, now, goal=goal.id, detail=why))
        for sub in goal.goals():
            if sub is not goal and sub.status.finished:
                continue  # its behaviors retired when it ended
            sub.status = status
            sub.finished_at = now
            for b in sub.behaviors:
                if isinstance(b, ParallelBehavior):
                    continue  # its children are goals of their own
                held = self._holders[b.resource]
                if held is not None and held.behavior is b:
                    self._holders[b.resource] = None
                with contextlib.suppress(Exception):  # it is over anyway; the step goes on
                    b.retired(status, now)
        if goal is root:
            self._ended.append(goal.id)
            self._general.pop(goal.id, None)
            group = self._group_of.pop(goal.id, None)
            if group is not None:
                group.discard(goal.id)
        if status is GoalStatus.FAILED and goal is not root:
            self._finish(root, GoalStatus.FAILED, now, events, why)
