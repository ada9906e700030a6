"""The loop's store rows that failed to commit, kept to be written again.

The loop never waits for the disk: each cycle hands its task rows and events to the store's
writer thread and moves on. If that write fails (disk full, I/O error, a read-only file),
dropping the rows would leave the store behind the loop for good: a task completed or
cancelled during the outage would come back to life after a restart. So a failed write's
rows are noted here and sent again with every later write until one commits.

Task rows are not kept as they were: a retry writes each task's *current* record (always
the newest, whatever order the failures arrive in), and only for tasks the table still holds
(a refused submission is forgotten, so its rows are never written). Events never change once
made, so they are kept as encoded and written again as they are.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from app.store import Rows
from app.store_rows import EventRow

RowItem = tuple[dict[str, Any] | None, dict[str, Any] | None, str]

Current = Callable[[str], dict[str, Any] | None]
"""A task id's current stored form, or ``None`` once the table no longer holds it."""


class Unsaved:
    def __init__(self) -> None:
        self._tasks: set[str] = set()
        self._events: dict[tuple[str, int], EventRow] = {}

    def __len__(self) -> int:
        return len(self._tasks) + len(self._events)

    def failed(self, rows: Rows) -> None:
        """``rows`` did not commit: write them again next time."""
        self._tasks.update(row[0] for row in rows.task_rows)
        for row in rows.event_rows:
            self._events[(row[0], row[1])] = row

    def with_retry(self, rows: Rows, current: Current) -> Rows:
        """``rows`` plus everything still unsaved (then forgotten here: a failure of the
        combined write notes it all again). The current task rows go last, so they win."""
        if not self:
            return rows
        tasks, self._tasks = self._tasks, set()
        events, self._events = self._events, {}
        items: list[RowItem] = [
            (data, None, "") for tid in sorted(tasks) if (data := current(tid)) is not None
        ]
        kept = tuple(row for row in events.values() if current(row[0]) is not None)
        return Rows(rows.task_rows + Rows.many(items).task_rows, rows.event_rows + kept)
