"""What the store could not commit yet, kept (bounded) to be written again.

The loop never waits for the disk: each cycle hands its task rows and events to the store's
writer thread and moves on. If that write fails (disk full, I/O error, a read-only file),
dropping the rows would leave the store behind the loop for good: a task completed or
cancelled during the outage would come back to life after a restart, and an e-stop latch
engaged during it would be forgotten. So failures are noted here and written again, with
the loop's next write, until one commits.

Nothing is kept as it was written. A task is one entry, whatever number of its writes
failed: its id and the first event ``seq`` not known to be stored; a retry writes the
task's *current* record (always the newest, whatever order the failures came in) and its
events from that ``seq`` on, from the record itself (events never change once made). So
memory is one entry per task, not one per failed row, and only the record of a task its
owner no longer holds (evicted from the loop's recent cache) is kept here. A task its owner
forgets (a refused submission) is never written. A meta value (the e-stop latch) is noted
by its writer *before* it writes, so the newest value is the one retried.

At most ``limit`` tasks are kept: past it entries are dropped, the records kept here first
(longest evicted first: they are what costs memory, the others are an id and a number),
then the task that failed least recently; each drop is counted and logged (that task's
latest state would be lost to a restart). The loop's own table bounds the others (its
unfinished tasks and recent cache), so only an outage during which more than ``limit``
tasks leave the loop's recent cache reaches the limit.

A task the owner evicts while a write of its rows is still unanswered is held here until
the owner's next write is answered (writes are answered in order, so by then any failure of
its rows is known): a failure noted after the eviction still finds the record.

One retry is in flight at a time. It does not take the entries out: they stay (and are
reported) until the retry's commit, which clears those that did not fail again since.
Writing a row twice is harmless (upserts), so when in doubt an entry is kept. While retries
keep failing, the task rows wait 1, 2, 4 ... at most ``BACKOFF`` of the owner's flushes (the
loop's cycles) between retries, so a full disk is not hammered with the whole backlog every
cycle, and are retried at once when the store has committed anything since; meta values
are cheap and retried with every flush. Closing, the store tries once more, whatever the
backoff says.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from app.store_rows import EventRow, Rows, TaskRow, event_row, task_row

log = logging.getLogger("abbra.store")

LIMIT = 10_000
"""Tasks kept at most by default (``Settings.store_unsaved_limit``)."""

BACKOFF = 32
"""Most of the owner's flushes between two retries of task rows while retries fail."""

_ROW_ONLY = 1 << 62
"""The first-unsaved ``seq`` of a task whose row, but no event, failed."""


class Record(Protocol):
    """What a retry needs of a task's record (:class:`~app.runtime.taskrecord.TaskRecord`)."""

    @property
    def id(self) -> str: ...

    @property
    def events(self) -> tuple[dict[str, Any], ...]: ...

    def stored(self) -> dict[str, Any]: ...


Current = Callable[[str], Record | None]
"""A task id's current record, or ``None`` once its owner no longer holds it."""


@dataclass(slots=True)
class Retry:
    """A retry's rows and what they cover: ``stamp`` at sending, task id -> last ``seq``
    sent, meta keys sent."""

    rows: Rows
    stamp: int
    tasks: dict[str, int] = field(default_factory=dict)
    meta: tuple[str, ...] = ()


class Unsaved:
    def __init__(self, limit: int = LIMIT) -> None:
        self.limit = limit
        self._tasks: dict[str, tuple[int, int]] = {}
        """Task id -> (first event seq not known to be stored, stamp of its last failure)."""
        self._kept: dict[str, Record] = {}
        """Records of unsaved tasks their owner no longer holds."""
        self._encoded: dict[str, tuple[Record, int, TaskRow, tuple[EventRow, ...]]] = {}
        """The last retry's rows of a task, reused while its record and first seq hold."""
        self._limbo: dict[str, Record] = {}
        """Records evicted while a write of their rows may still fail."""
        self._evicted: list[str] = []
        self._meta: dict[str, tuple[str, int]] = {}
        self._stamp = 0
        self._flying = False
        self._backoff = 0
        self._skip = 0
        self._commits = 0
        self._current: Current | None = None
        self.dropped = 0
        """Tasks whose unsaved state was dropped at the limit (since start)."""

    def __len__(self) -> int:
        """Entries retained: tasks plus meta values."""
        return len(self._tasks) + len(self._meta)

    @property
    def tasks(self) -> int:
        return len(self._tasks)

    def meta(self, key: str) -> str | None:
        """The value of ``key`` that is not stored yet, or ``None`` once it is."""
        item = self._meta.get(key)
        return None if item is None else item[0]

    # -- noting ----------------------------------------------------------------------------
    def keep(self, key: str, value: str) -> int:
        """``key`` is about to be written as ``value``: retried until a write of it commits
        (see :meth:`saved`); returns the stamp to hand to :meth:`saved`."""
        self._stamp += 1
        self._meta[key] = (value, self._stamp)
        return self._stamp

    def saved(self, key: str, stamp: int) -> None:
        """The write of ``key`` noted at ``stamp`` committed (a newer value stays)."""
        item = self._meta.get(key)
        if item is not None and item[1] <= stamp:
            del self._meta[key]

    def failed(self, rows: Rows) -> int:
        """``rows`` did not commit: their tasks are written again. Returns how many tasks
        were dropped at the limit."""
        self._stamp += 1
        firsts: dict[str, int] = {row[0]: _ROW_ONLY for row in rows.task_rows}
        for task_id, seq, _ in rows.event_rows:
            firsts[task_id] = min(seq, firsts.get(task_id, _ROW_ONLY))
        for task_id, seq in firsts.items():
            old = self._tasks.pop(task_id, None)  # and in again last: least recent first
            self._tasks[task_id] = (seq if old is None else min(seq, old[0]), self._stamp)
        dropped = 0
        while len(self._tasks) > self.limit:
            # The records kept here first, longest evicted first (they are what costs
            # memory); then the task that failed least recently.
            task_id = next(iter(self._kept or self._tasks))
            self._drop(task_id)
            dropped += 1
        if dropped:
            self.dropped += dropped
            log.error(
                "store: %d unsaved tasks dropped at the limit of %d (%d so far): their "
                "latest state is lost if the service restarts before the store works again",
                dropped, self.limit, self.dropped,
            )  # fmt: skip
        return dropped

    def evicted(self, record: Record) -> None:
        """The owner no longer holds ``record``: kept here while it may be unsaved."""
        if record.id in self._tasks:
            self._kept[record.id] = record
        else:
            self._limbo[record.id] = record
            self._evicted.append(record.id)

    def take_evicted(self) -> list[str]:
        """Ids evicted since the last call: hand them to :meth:`answered` once the owner's
        write that follows is answered."""
        ids, self._evicted = self._evicted, []
        return ids

    def answered(self, evicted: list[str]) -> None:
        """Failures of rows written before are known now: keep what is unsaved."""
        for task_id in evicted:
            record = self._limbo.pop(task_id, None)
            if record is not None and task_id in self._tasks:
                self._kept[task_id] = record

    def forget(self, task_id: str) -> None:
        """Never write ``task_id`` (a submission that was refused)."""
        self._drop(task_id)
        self._limbo.pop(task_id, None)

    def _drop(self, task_id: str) -> None:
        self._tasks.pop(task_id, None)
        self._kept.pop(task_id, None)
        self._encoded.pop(task_id, None)

    # -- writing again ---------------------------------------------------------------------
    def retry(self, current: Current, commits: int) -> Retry | None:
        """The rows of everything unsaved that is due (``commits``: how many batches the
        store has committed so far), or ``None`` (nothing, or a retry still in flight);
        hand the outcome to :meth:`settled`."""
        self._current = current
        if self._flying or not self:
            return None
        due = self._skip == 0 or commits != self._commits
        self._skip = 0 if due else self._skip - 1
        rows, sent = self._rows(current, tasks=due)
        if rows is None:
            return None
        self._flying = True
        return Retry(rows, self._stamp, sent, tuple(key for key, _ in rows.meta_rows))

    def last_try(self) -> Rows | None:
        """Everything unsaved, due or not (the store is closing: there is no next time)."""
        if not self or self._current is None:
            return None
        return self._rows(self._current, tasks=True)[0]

    def _rows(self, current: Current, *, tasks: bool) -> tuple[Rows | None, dict[str, int]]:
        task_rows: list[TaskRow] = []
        events: list[EventRow] = []
        sent: dict[str, int] = {}
        for task_id, (first, _) in list(self._tasks.items()) if tasks else ():
            record = current(task_id) or self._kept.get(task_id) or self._limbo.get(task_id)
            if record is None:  # its owner forgot it: never written
                self._drop(task_id)
                continue
            task, task_events = self._encode(task_id, record, first)
            task_rows.append(task)
            events.extend(task_events)
            sent[task_id] = len(record.events)
        meta = tuple((key, value) for key, (value, _) in self._meta.items())
        if not task_rows and not meta:
            return None, sent
        return Rows(tuple(task_rows), tuple(events), meta), sent

    def _encode(
        self, task_id: str, record: Record, first: int
    ) -> tuple[TaskRow, tuple[EventRow, ...]]:
        """The task's row and its events from ``first`` on, encoded once per record."""
        cached = self._encoded.get(task_id)
        if cached is not None and cached[0] is record and cached[1] == first:
            return cached[2], cached[3]
        task = task_row(record.stored())
        events = tuple(event_row(task_id, ev) for ev in record.events[first - 1 :])
        self._encoded[task_id] = (record, first, task, events)
        return task, events

    def settled(self, retry: Retry, ok: bool, commits: int) -> None:
        """``retry`` committed (``ok``) or failed (then :meth:`failed` has its rows);
        ``commits``: the store's count now."""
        self._flying = False
        if not ok:
            if retry.tasks:  # wait longer before the next retry of the task rows
                self._backoff = min(2 * self._backoff or 1, BACKOFF)
                self._skip, self._commits = self._backoff, commits
            return
        self._backoff = self._skip = 0
        for task_id, last in retry.tasks.items():
            item = self._tasks.get(task_id)
            if item is None:
                continue
            if item[1] <= retry.stamp:
                self._drop(task_id)
            else:  # failed again since: what the retry wrote is stored
                self._tasks[task_id] = (max(item[0], last + 1), item[1])
        for key in retry.meta:
            self.saved(key, retry.stamp)
