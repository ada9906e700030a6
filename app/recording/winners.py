"""Winner changes over time, kept in the store: the history behind ``GET /api/v1/auctions``.

:class:`WinnerLog` is a cycle listener. Each cycle it compares the resources' holders
with the last ones it saw (a dict comparison on the loop thread); a change becomes a row
``(t, resource, task, behavior)`` queued to the store's writer thread, never waited for.
Rows have the shape of a scenario's ``timeline``: ``task`` is the task's label and
``behavior`` its behavior's kind (plus ``behavior_id`` and ``task_id``), all ``None`` when
nothing holds the resource.
:meth:`WinnerLog.history` reads them back (robot time ``since``, one resource or all).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Mapping
from typing import Any, Protocol

TABLE = (
    "CREATE TABLE IF NOT EXISTS winners (t REAL NOT NULL, resource TEXT NOT NULL, task TEXT,"
    " behavior TEXT, behavior_id TEXT, task_id TEXT)",
    "CREATE INDEX IF NOT EXISTS winners_t ON winners (t)",
)

#: At most this many changes per answer (the oldest first after ``since``).
LIMIT = 10_000


class Jobs(Protocol):
    """What the log needs from :class:`~app.store.Store`: ordered jobs on its writer thread,
    reads on its reader connection."""

    def submit(self, job: Any) -> Any: ...

    async def flush(self) -> None: ...

    async def read(self, job: Any) -> Any: ...


Change = dict[str, Any]


class WinnerLog:
    def __init__(self, store: Jobs) -> None:
        self.store = store
        self._last: dict[str, str | None] = {}
        self._created = False
        """The table is made by the first write (the store opens after the log is made)."""

    def observe(self, t: float, changes: list[Change]) -> None:
        if changes:
            if not self._created:
                self._created = True
                self.store.submit(_create)
            rows = [(t, c["resource"], c["task"], c["behavior"], c["behavior_id"], c["task_id"])
                    for c in changes]  # fmt: skip
            self.store.submit(
                lambda c: c.executemany("INSERT INTO winners VALUES (?, ?, ?, ?, ?, ?)", rows)
            )

    def changes(
        self,
        holders: Mapping[str, tuple[str, str] | None],
        label_of: Any,
        kind_of: Any,
    ) -> list[Change]:
        """The resources whose holder differs from the last seen (and remember the new)."""
        out: list[Change] = []
        for resource, held in holders.items():
            behavior_id = held[1] if held else None
            if resource in self._last and self._last[resource] == behavior_id:
                continue
            self._last[resource] = behavior_id
            out.append({
                "resource": resource,
                "task": label_of(held[0]) if held else None,
                "behavior": kind_of(resource, behavior_id) if held else None,
                "behavior_id": behavior_id,
                "task_id": held[0] if held else None,
            })  # fmt: skip
        return out

    async def history(
        self, since: float | None = None, resource: str | None = None, limit: int = LIMIT
    ) -> list[Change]:
        """Winner changes at robot time ``since`` or later, oldest first."""
        sql = "SELECT t, resource, task, behavior, behavior_id, task_id FROM winners WHERE t >= ?"
        args: list[Any] = [-1e300 if since is None else since]
        if resource is not None:
            sql += " AND resource = ?"
            args.append(resource)
        sql += " ORDER BY t, rowid LIMIT ?"
        args.append(limit)

        def job(c: sqlite3.Connection) -> list[Change]:
            try:
                rows = c.execute(sql, args).fetchall()
            except sqlite3.OperationalError as exc:
                if "no such table" in str(exc):  # nobody has won anything yet
                    return []
                raise
            return [
                {
                    "t": t,
                    "resource": r,
                    "task": task,
                    "behavior": b,
                    "behavior_id": bid,
                    "task_id": tid,
                }
                for t, r, task, b, bid, tid in rows
            ]

        if self._created:  # this log writes: what it queued first (the web server's only reads)
            await self.store.flush()
        result: list[Change] = await self.store.read(job)
        return result


def _create(c: sqlite3.Connection) -> None:
    for statement in TABLE:
        c.execute(statement)
