"""The rows the store writes and reads: task and event rows, encoded on the caller's thread.

A :class:`Rows` job carries task rows, event rows and meta values (such as the e-stop
latch) that commit (or fail) together; runs of them are written as multi-row statements
(:func:`write_rows`). :func:`stored` reads tasks
with their event logs back as :class:`StoredTask`.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from typing import Any

from app.jsonio import dumps_text


@dataclass(frozen=True, slots=True)
class StoredTask:
    """A task row as loaded at start-up: its record and its event log, oldest first."""

    data: dict[str, Any]
    events: list[dict[str, Any]]


FINISHED_SQL = "'completed', 'missed', 'cancelled', 'failed'"


def stored(c: sqlite3.Connection, where: str, args: tuple[Any, ...]) -> list[StoredTask]:
    """Tasks matching ``where`` with their events, in submission order."""
    rows = c.execute(f"SELECT id, data FROM tasks WHERE {where} ORDER BY ord", args).fetchall()
    if not rows:
        return []
    events: dict[str, list[dict[str, Any]]] = {}
    ids = [r[0] for r in rows]
    for k in range(0, len(ids), 500):
        chunk = ids[k : k + 500]
        marks = ",".join("?" * len(chunk))
        for task_id, data in c.execute(
            f"SELECT task_id, data FROM events WHERE task_id IN ({marks}) ORDER BY task_id, seq",
            chunk,
        ):
            events.setdefault(task_id, []).append(json.loads(data))
    return [StoredTask(json.loads(data), events.get(task_id, [])) for task_id, data in rows]


TaskRow = tuple[str, int, str, str | None, str]
"""A ``tasks`` row: id, ord, status, idempotency key, the record as JSON."""
EventRow = tuple[str, int, str]
"""An ``events`` row: task id, seq, the event as JSON."""
MetaRow = tuple[str, str]
"""A ``meta`` row: key, value."""

SET_META = (
    "INSERT INTO meta (key, value) VALUES (?, ?) "
    "ON CONFLICT(key) DO UPDATE SET value = excluded.value"
)

_ROWS_PER_STATEMENT = 400
"""Rows per multi-row statement (well under SQLite's limit of host parameters)."""


@dataclass(frozen=True, slots=True)
class Rows:
    """A write of task rows, event rows and meta values, encoded on the caller's thread;
    one job, so it commits (or fails) as a unit."""

    task_rows: tuple[TaskRow, ...] = ()
    event_rows: tuple[EventRow, ...] = ()
    meta_rows: tuple[MetaRow, ...] = ()

    def __add__(self, other: Rows) -> Rows:
        """Both writes as one (``other``'s rows after, so they win)."""
        return Rows(
            self.task_rows + other.task_rows,
            self.event_rows + other.event_rows,
            self.meta_rows + other.meta_rows,
        )

    def tasks(self) -> list[TaskRow]:
        return list(self.task_rows)

    def events(self) -> list[EventRow]:
        return list(self.event_rows)

    @classmethod
    def of(
        cls, data: dict[str, Any] | None, event: dict[str, Any] | None, task_id: str = ""
    ) -> Rows:
        return cls.many([(data, event, task_id)])

    @classmethod
    def many(cls, items: list[tuple[dict[str, Any] | None, dict[str, Any] | None, str]]) -> Rows:
        """Rows for (task data or None, event or None, task id when data is None) items."""
        tasks: list[TaskRow] = []
        events: list[EventRow] = []
        for data, event, task_id in items:
            if data is not None:
                task_id = data["id"]
                tasks.append(task_row(data))
            if event is not None:
                events.append(event_row(task_id, event))
        return cls(tuple(tasks), tuple(events))


def task_row(data: dict[str, Any]) -> TaskRow:
    return (data["id"], data["ord"], data["status"], data.get("idempotency_key"), dumps_text(data))


def event_row(task_id: str, event: dict[str, Any]) -> EventRow:
    return (task_id, event["seq"], dumps_text(event))


def write_rows(
    c: sqlite3.Connection,
    tasks: list[TaskRow],
    events: list[EventRow],
    meta: list[MetaRow] | tuple[MetaRow, ...] = (),
) -> None:
    """Upsert task rows and meta values (in order: a later row for the same id or key
    wins) and insert events."""
    for k in range(0, len(tasks), _ROWS_PER_STATEMENT):
        chunk = tasks[k : k + _ROWS_PER_STATEMENT]
        c.execute(
            "INSERT INTO tasks (id, ord, status, idempotency_key, data) VALUES "
            + ",".join(["(?, ?, ?, ?, ?)"] * len(chunk))
            + " ON CONFLICT(id) DO UPDATE SET status = excluded.status, data = excluded.data",
            [v for row in chunk for v in row],
        )
    for k in range(0, len(events), _ROWS_PER_STATEMENT):
        chunk_e = events[k : k + _ROWS_PER_STATEMENT]
        c.execute(
            "INSERT OR REPLACE INTO events (task_id, seq, data) VALUES "
            + ",".join(["(?, ?, ?)"] * len(chunk_e)),
            [v for row in chunk_e for v in row],
        )
    if meta:
        c.executemany(SET_META, meta)
