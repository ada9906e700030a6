"""The arbiter: every mutex, every goal, one pure ``step(snapshot, now)`` per control cycle.

Tasks (top-level goals) are added and cancelled between steps (paper eq. 2): the next step
applies the change before any bid. A step then walks every unfinished task (completing
achieved goals, expanding parallel behaviors and behavior chains: :mod:`~app.arbiter.lifecycle`),
collects offers, drops critical tasks whose estimate no longer fits (the late rule), and
runs one round per resource (behavior sets per resource are disjoint, eq. 1): the offers
become one bid table in task order (:mod:`~app.arbiter.bid_table`), the mutex decides it
(:mod:`~app.arbiter.decision`), winners and losers hear of it and each winner gives its
command. Single-behavior tasks whose class bids in columns form bidder groups
(:mod:`~app.arbiter.bidder_groups`): thousands cost a few array operations. A behavior that
raises fails its own task; the step goes on.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from app.arbiter.behavior import Behavior, Offer
from app.arbiter.bid_table import BidTable, Owner, merge, offers_table
from app.arbiter.bidder_groups import BidderGroup, batchable
from app.arbiter.decision import Mutex
from app.arbiter.events import Event, EventKind
from app.arbiter.goal import Goal, GoalStatus
from app.arbiter.lifecycle import Lifecycle, all_goals, all_leaves
from app.arbiter.round_record import AuctionRecord, LazyBids

#: Order keys: task sequence number times this, plus the leaf's index within the task.
_LEAF_SLOTS = 4096
#: An offer made one by one: who made it, the offer, its order key.
Entry = tuple[Owner, Offer, int]


@dataclass(slots=True)
class StepResult:
    """What one control cycle decided, per resource: the command (``None``: nothing holds
    it), the round's record, the holder's (task id, behavior id); and the events."""

    commands: dict[str, Any]
    events: list[Event]
    auctions: dict[str, AuctionRecord]
    holders: dict[str, tuple[str, str] | None] = field(default_factory=dict)


class Arbiter(Lifecycle):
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
        self._general: dict[str, Goal] = {}
        self._groups: dict[tuple[type[Behavior], str], BidderGroup] = {}
        self._group_of: dict[str, BidderGroup] = {}
        self._ended: list[str] = []
        self._seq: dict[str, int] = {}
        self._next_seq = itertools.count()

    def add(self, task: Goal) -> None:
        """Queue ``task`` for the next step; ``ValueError`` for an id in use or a resource
        this arbiter lacks."""
        if task.id in self.tasks or task.id in self._pending_add:
            raise ValueError(f"task id {task.id!r} is already in use")
        ids: set[str] = set()
        for _, b in all_leaves(task):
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
        tasks = self.tasks
        gone = [t for t in dict.fromkeys(self._ended) if t in tasks and tasks[t].status.finished]
        self._ended.clear()
        for tid in gone:
            self._seq.pop(tid, None)
            self._behavior_ids.difference_update(b.id for _, b in all_leaves(tasks.pop(tid)))
        return gone

    @property
    def resources(self) -> list[str]:
        return list(self.mutexes)

    def unfinished(self) -> list[Goal]:
        if not self._ended:  # tasks end only through _finish: none since remove_finished
            return list(self.tasks.values())
        return [t for t in self.tasks.values() if not t.status.finished]

    def estimates(self) -> dict[str, float]:
        """Task id -> latest finite estimated seconds to finish, every unfinished task."""
        out: dict[str, float] = {}
        rest: list[Goal] = list(self._general.values())
        for group in self._groups.values():
            got = group.estimates()
            if got is None:  # membership changed since its last collect: ask each task
                rest.extend(t for t, _ in group.members.values())
            else:
                out.update(got)
        for task in rest:
            est = task.last_estimate
            if est is not None and math.isfinite(est) and not task.status.finished:
                out[task.id] = est
        return out

    def step(self, snapshot: Any, now: float) -> StepResult:
        """Run one control cycle at time ``now`` (seconds) over ``snapshot``."""
        try:
            finite = math.isfinite(now)
        except TypeError:
            finite = False
        if not finite:
            raise ValueError(f"step: now is {now!r}, not a finite number of seconds")
        events: list[Event] = []
        self._apply_pending(now, events)

        def fail(owner: Owner, message: str) -> None:
            self._finish(owner.task, GoalStatus.FAILED, now, events, detail=message)

        entries: dict[str, list[Entry]] = {r: [] for r in self.mutexes}
        tables: dict[str, list[BidTable]] = {r: [] for r in self.mutexes}
        mark = len(events)
        for task in list(self._general.values()):
            self._collect_task(task, snapshot, now, events, entries)
        for group in list(self._groups.values()):
            self._collect_group(group, snapshot, now, events, entries, tables)
        if self._groups and len(events) > mark + 1:  # report in task order, as bids are
            seq = self._seq
            events[mark:] = sorted(events[mark:], key=lambda e: seq.get(e.task, -1))

        commands: dict[str, Any] = {}
        auctions: dict[str, AuctionRecord] = {}
        holders: dict[str, tuple[str, str] | None] = {}
        for resource in self.mutexes:
            live = [e for e in entries[resource] if not e[0].task.status.finished]
            one_by_one = offers_table(live, fail)
            parts = ([one_by_one] if one_by_one is not None else []) + tables[resource]
            table = merge(parts) if parts else None
            auctions[resource], commands[resource] = self._settle(
                resource, table, snapshot, now, events
            )
            held = self._holders[resource]
            holders[resource] = (held.task.id, held.behavior.id) if held else None
        return StepResult(commands=commands, events=events, auctions=auctions, holders=holders)

    def _apply_pending(self, now: float, events: list[Event]) -> None:
        for task in self._pending_add.values():
            self.tasks[task.id] = task
            self._seq[task.id] = next(self._next_seq)
            if task.start is None:
                task.start = now
            for sub in all_goals(task):
                if sub.start is None:
                    sub.start = task.start
                for b in sub.behaviors:
                    for pre in b.prerequisites if isinstance(b, Behavior) else ():
                        if pre.parent is None:
                            pre.parent = sub
            member = batchable(task)
            if member is None:
                self._general[task.id] = task
                continue
            key = (type(member), member.resource)
            group = self._groups.get(key)
            if group is None:
                group = self._groups[key] = BidderGroup(*key)
            group.add(task, self._seq[task.id] * _LEAF_SLOTS)
            self._group_of[task.id] = group
        self._pending_add.clear()
        for tid in self._pending_cancel:
            gone = self.tasks.get(tid)
            if gone is not None and not gone.status.finished:
                self._finish(gone, GoalStatus.CANCELLED, now, events)
        self._pending_cancel.clear()

    def _collect_task(
        self,
        task: Goal,
        snapshot: Any,
        now: float,
        events: list[Event],
        out: dict[str, list[Entry]],
    ) -> None:
        """Expand ``task``, take its behaviors' offers, judge it late or not (a behavior
        that raises fails the task, not the loop)."""
        if not task.status.finished:
            found = self._guarded(
                task, lambda: self._collect(task, snapshot, now, events), now, events
            )
            for e in found or ():
                out[e[0].behavior.resource].append(e)

    def _collect(self, task: Goal, snapshot: Any, now: float, events: list[Event]) -> list[Entry]:
        leaves = self._expand(task, task, snapshot, now, events)
        if task.status.finished:
            return []
        base = self._seq.get(task.id, 0) * _LEAF_SLOTS
        entries: list[Entry] = []
        offered: list[tuple[Behavior, float | None]] = []
        for i, (leaf, b) in enumerate(leaves):
            offer = b.offer(snapshot, now)
            offered.append((b, None if offer is None else offer.time_left))
            if offer is not None:
                entries.append((Owner(task, leaf, b), offer, base + i))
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
        self,
        group: BidderGroup,
        snapshot: Any,
        now: float,
        events: list[Event],
        entries: dict[str, list[Entry]],
        tables: dict[str, list[BidTable]],
    ) -> None:
        for _ in range(3):
            got = group.collect(snapshot, now)
            if got is None or not got.completed:
                break
            for o in got.completed:
                self._finish(o.task, GoalStatus.COMPLETED, now, events)
        else:
            got = None
        if got is None:  # ask each behavior
            for tid in list(group.members):
                self._collect_task(self.tasks[tid], snapshot, now, events, entries)
            return
        for o, estimate in got.missed:
            self._miss(o.task, estimate, now, events)
        for o, message in got.invalid:
            self._finish(o.task, GoalStatus.FAILED, now, events, detail=message)
        for o in got.activated:
            o.task.status = GoalStatus.ACTIVE
            events.append(Event(EventKind.ACTIVE, o.task.id, now, goal=o.task.id))
        if got.table is not None:
            tables[group.resource].append(got.table)

    def _settle(
        self, resource: str, table: BidTable | None, snapshot: Any, now: float, events: list[Event]
    ) -> tuple[AuctionRecord, Any]:
        """Decide ``resource``'s round; the holder that lost it and the winner hear of it,
        the holder gives its command."""
        mutex = self.mutexes[resource]
        round_input, outcome, w = None, None, None
        if table is None:
            mutex.holder = None
        else:
            round_input, outcome = mutex.decide(table, now)
            w = None if outcome.index is None else table.owners[outcome.index]
        held = self._holders[resource]
        if held is not None and (w is None or held.behavior is not w.behavior):
            held.behavior.winning = False
            self._holders[resource] = None
            if not held.task.status.finished:
                b = held.behavior
                events.append(Event(EventKind.LOST, held.task.id, now, None, b.id, resource))
                self._guarded(held.task, lambda: b.preempted(now), now, events)
        command: Any = None
        if w is not None and not w.task.status.finished:
            if self._holders[resource] is None:
                self._holders[resource] = w
                w.behavior.winning = w.task.ever_won = True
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
        if held is None:
            mutex.holder = None
        winner, task = (held.behavior.id, held.task.id) if held else (None, None)
        record = AuctionRecord(
            resource, now, winner, task, LazyBids(table, outcome), round_input, outcome
        )
        return record, command if held else None
