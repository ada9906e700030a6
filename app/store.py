"""The SQLite store: tasks and their event logs, written by one writer thread.

The control loop must never wait for the disk, and an accepted task must survive a crash.
Both hold because every write goes through one FIFO queue drained by a dedicated writer
thread, which commits each batch of jobs in one transaction (WAL mode, ``synchronous=NORMAL``:
a commit survives the process being killed). The API *awaits* the insert of a new task before
it answers 201; the loop *enqueues* status updates and events and moves on. FIFO order means
a task's events are always written after the task itself.

Tables: ``tasks`` (one row per task: indexed columns plus the full record as JSON),
``events`` (``(task_id, seq)`` primary key, append-only) and ``meta`` (small key/values, such
as the last robot time so a restarted clock never runs backwards).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import queue
import sqlite3
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.store_rows import (
    FINISHED_SQL,
    SET_META,
    EventRow,
    MetaRow,
    Rows,
    StoredTask,
    TaskRow,
    event_row,
    stored,
    write_rows,
)
from app.store_unsaved import LIMIT, Unsaved

__all__ = ["Rows", "Store", "StoredTask"]

SCHEMA = """
CREATE TABLE IF NOT EXISTS tasks (
    id TEXT PRIMARY KEY,
    ord INTEGER NOT NULL,
    status TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    data TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS tasks_ord ON tasks (ord);
CREATE TABLE IF NOT EXISTS events (
    task_id TEXT NOT NULL,
    seq INTEGER NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (task_id, seq)
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""

Job = Callable[[sqlite3.Connection], Any]
_STOP = object()
_MAX_BATCH = 1000


class Store:
    """SQLite behind a writer thread. Create, :meth:`open`, use, then :meth:`close`.

    ``unsaved`` holds what failed to commit, for its writers to send again (at most
    ``unsaved_limit`` tasks): the loop's task rows and the e-stop latch."""

    def __init__(self, path: str | Path, *, unsaved_limit: int = LIMIT) -> None:
        self.path = str(path)
        self.unsaved = Unsaved(unsaved_limit)
        self._jobs: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._conn: sqlite3.Connection | None = None
        self.writes = 0
        self.batches = 0
        self.commits = 0
        """Batches that changed the database (the writer thread counts): a store that
        fails to write does not count up, reads and empty jobs neither."""
        self.errors: list[str] = []
        self._reader: sqlite3.Connection | None = None
        self._read_lock = threading.Lock()

    # -- lifecycle ----------------------------------------------------------------------
    def open(self) -> None:
        """Open (creating) the database and start the writer thread."""
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
        conn.execute("PRAGMA busy_timeout=5000")
        conn.executescript(SCHEMA)
        self._conn = conn
        self._thread = threading.Thread(target=self._run, name="abbra-store", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Write everything queued (and what is unsaved, once more), then stop the thread
        and close the file."""
        if self._thread is not None:
            last = self.unsaved.last_try()
            if last is not None:
                self._jobs.put((last, None))
            self._jobs.put(_STOP)
            self._thread.join()
            self._thread = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        with self._read_lock:
            if self._reader is not None:
                self._reader.close()
                self._reader = None

    @property
    def journal_mode(self) -> str:
        return str(self._call_sync(lambda c: c.execute("PRAGMA journal_mode").fetchone()[0]))

    # -- writing --------------------------------------------------------------------------
    def submit(self, job: Job) -> concurrent.futures.Future[Any]:
        """Queue ``job(conn)``; it runs in order on the writer thread."""
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()
        if self._thread is None:
            fut.set_exception(RuntimeError("the store is not open"))
            return fut
        self._jobs.put((job, fut))
        return fut

    async def run(self, job: Job) -> Any:
        """Queue ``job`` and wait until it is committed."""
        return await self._wait(job)

    async def insert_task(self, data: dict[str, Any], event: dict[str, Any] | None) -> None:
        """Persist a new task (and its first event); returns once committed."""
        await self._wait(Rows.of(data, event))

    async def save_task(self, data: dict[str, Any], event: dict[str, Any] | None) -> None:
        await self._wait(Rows.of(data, event))

    def save_task_nowait(self, data: dict[str, Any], event: dict[str, Any] | None) -> None:
        """Queue an update of a task (and one event) without waiting: the loop's path."""
        self._nowait(Rows.of(data, event))

    def add_event_nowait(self, task_id: str, event: dict[str, Any]) -> None:
        self._nowait(Rows((), (event_row(task_id, event),)))

    def write(self, rows: Rows) -> asyncio.Future[Any]:
        """Queue ``rows`` as one unit; the future (of the running loop) resolves once they
        are committed, or fails with the reason, having written none of them."""
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        if self._thread is None:
            fut.set_exception(RuntimeError("the store is not open"))
        else:
            self._jobs.put((rows, fut))
        return fut

    def write_nowait(self, rows: Rows) -> None:
        self._nowait(rows)

    async def _wait(self, job: Job | Rows) -> Any:
        """Queue ``job`` and wait for its commit. The waiter is an asyncio future that the
        writer thread resolves with one ``call_soon_threadsafe`` per committed batch."""
        if self._thread is None:
            raise RuntimeError("the store is not open")
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._jobs.put((job, fut))
        return await fut

    def _nowait(self, job: Job | Rows) -> None:
        if self._thread is not None:
            self._jobs.put((job, None))

    def set_meta_nowait(self, key: str, value: str) -> None:
        self._nowait(lambda c: c.execute(SET_META, (key, value)))

    async def flush(self) -> None:
        """Wait until every job queued so far is committed."""
        await self.run(lambda c: None)

    # -- reading -------------------------------------------------------------------------
    def load(self) -> list[StoredTask]:
        """Every task with its events, in submission order (tests, tools)."""
        result: list[StoredTask] = self._call_sync(lambda c: stored(c, "1", ()))
        return result

    def load_live(self, recent: int) -> tuple[list[StoredTask], list[StoredTask], int]:
        """At start-up: the unfinished tasks, the ``recent`` latest finished ones (both in
        submission order, with their events) and the highest ``ord`` ever given."""

        def job(c: sqlite3.Connection) -> tuple[list[StoredTask], list[StoredTask], int]:
            live = stored(c, f"status NOT IN ({FINISHED_SQL})", ())
            done = stored(
                c,
                f"id IN (SELECT id FROM tasks WHERE status IN ({FINISHED_SQL}) "
                "ORDER BY ord DESC LIMIT ?)",
                (recent,),
            )
            top = c.execute("SELECT COALESCE(MAX(ord), 0) FROM tasks").fetchone()[0]
            return live, done, int(top)

        result: tuple[list[StoredTask], list[StoredTask], int] = self._call_sync(job)
        return result

    async def read(self, job: Job) -> Any:
        """Run a read-only ``job(conn)`` on the reader connection (in a worker thread), so
        readers never queue behind writes; an in-memory store reads on its writer."""
        if self.path == ":memory:":
            return await self.run(job)
        return await asyncio.to_thread(self._read_sync, job)

    def _read_sync(self, job: Job) -> Any:
        with self._read_lock:
            if self._reader is None:
                self._reader = sqlite3.connect(
                    self.path, check_same_thread=False, isolation_level=None
                )
                self._reader.execute("PRAGMA busy_timeout=5000")
            return job(self._reader)

    async def get_task(self, task_id: str) -> StoredTask | None:
        found = await self.read(lambda c: stored(c, "id = ?", (task_id,)))
        return found[0] if found else None

    async def find_key(self, key: str) -> StoredTask | None:
        found = await self.read(lambda c: stored(c, "idempotency_key = ?", (key,)))
        return found[0] if found else None

    async def page(
        self, statuses: frozenset[str] | None, limit: int, offset: int
    ) -> tuple[list[dict[str, Any]], int]:
        """Task data in submission order, filtered by status; and how many match."""
        where: str = "1"
        args: tuple[str, ...] = ()
        if statuses is not None:
            where = "status IN (" + ",".join("?" * len(statuses)) + ")"
            args = tuple(sorted(statuses))

        def job(c: sqlite3.Connection) -> tuple[list[dict[str, Any]], int]:
            total = c.execute(f"SELECT COUNT(*) FROM tasks WHERE {where}", args).fetchone()[0]
            rows = c.execute(
                f"SELECT data FROM tasks WHERE {where} ORDER BY ord LIMIT ? OFFSET ?",
                (*args, limit, offset),
            ).fetchall()
            return [json.loads(r[0]) for r in rows], int(total)

        result: tuple[list[dict[str, Any]], int] = await self.read(job)
        return result

    def get_meta(self, key: str) -> str | None:
        row = self._call_sync(
            lambda c: c.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        )
        return None if row is None else str(row[0])

    def _call_sync(self, job: Job) -> Any:
        return self.submit(job).result()

    # -- the writer thread ----------------------------------------------------------------
    def _run(self) -> None:
        conn = self._conn
        assert conn is not None
        stop = False
        while not stop:
            batch = [self._jobs.get()]
            while len(batch) < _MAX_BATCH:
                try:
                    batch.append(self._jobs.get_nowait())
                except queue.Empty:
                    break
            stop = any(item is _STOP for item in batch)
            jobs = [item for item in batch if item is not _STOP]
            changes = conn.total_changes
            try:
                try:
                    done = self._commit(conn, jobs, isolate=False)
                except _JobFailed:
                    # Some job raised: replay the batch with a savepoint around each job,
                    # so only that one fails and the others still commit.
                    done = self._commit(conn, jobs, isolate=True)
            except Exception as exc:  # the writer thread goes on whatever happens
                _rollback(conn)
                done = [(fut, None, exc) for _, fut in jobs]
            self.batches += 1
            self.writes += len(done)
            if conn.total_changes != changes and any(error is None for _, _, error in done):
                self.commits += 1
            _resolve(done)

    def _commit(self, conn: sqlite3.Connection, jobs: list[Any], *, isolate: bool) -> _Done:
        """Run ``jobs`` in one transaction. Optimistically, runs of row jobs are written with
        one multi-row statement per table (a few GIL round trips for the whole batch rather
        than several per job) and any failure raises :class:`_JobFailed`; ``isolate`` runs
        each job under its own savepoint, so a bad one fails alone."""
        conn.execute("BEGIN")
        if isolate:
            return self._commit_isolated(conn, jobs)
        done: _Done = []
        tasks: list[TaskRow] = []
        events: list[EventRow] = []
        meta: list[MetaRow] = []
        try:
            for job, fut in jobs:
                if isinstance(job, Rows):
                    tasks.extend(job.task_rows)
                    events.extend(job.event_rows)
                    meta.extend(job.meta_rows)
                    done.append((fut, None, None))
                    continue
                write_rows(conn, tasks, events, meta)  # what came before this job, first
                tasks, events, meta = [], [], []
                done.append((fut, job(conn), None))
            write_rows(conn, tasks, events, meta)
        except Exception as exc:
            _rollback(conn)
            raise _JobFailed from exc
        return self._finish_commit(conn, done)

    def _commit_isolated(self, conn: sqlite3.Connection, jobs: list[Any]) -> _Done:
        done: _Done = []
        for job, fut in jobs:
            try:
                conn.execute("SAVEPOINT job")
                if isinstance(job, Rows):
                    write_rows(conn, job.tasks(), job.events(), job.meta_rows)
                    result = None
                else:
                    result = job(conn)
                conn.execute("RELEASE job")
                done.append((fut, result, None))
            except Exception as exc:  # a bad job must not take the others down
                self.errors.append(f"{type(exc).__name__}: {exc}")
                if conn.in_transaction:
                    conn.execute("ROLLBACK TO job")
                    conn.execute("RELEASE job")
                else:  # sqlite rolled it all back (disk full, I/O error): the jobs before too
                    done = [(f, None, e or exc) for f, _, e in done]
                    conn.execute("BEGIN")
                done.append((fut, None, exc))
        return self._finish_commit(conn, done)

    @staticmethod
    def _finish_commit(conn: sqlite3.Connection, done: _Done) -> _Done:
        try:
            conn.execute("COMMIT")
        except sqlite3.Error as exc:  # disk full and the like
            _rollback(conn)
            done = [(f, None, exc) for f, _, _ in done]
        return done


def _rollback(conn: sqlite3.Connection) -> None:
    """End the failed transaction (sqlite may have rolled it back itself: disk full, I/O
    error), so the writer thread goes on."""
    if conn.in_transaction:
        with contextlib.suppress(sqlite3.Error):
            conn.execute("ROLLBACK")


class _JobFailed(Exception):
    """A job raised in an optimistic (savepoint-free) batch."""


_Waiter = concurrent.futures.Future[Any] | asyncio.Future[Any]
_Done = list[tuple[_Waiter | None, Any, BaseException | None]]


def _resolve(done: _Done) -> None:
    """Hand every job's outcome to its waiter: thread futures directly, asyncio futures with
    one ``call_soon_threadsafe`` per event loop for the whole batch."""
    by_loop: dict[asyncio.AbstractEventLoop, _Done] = {}
    for item in done:
        fut = item[0]
        if isinstance(fut, asyncio.Future):
            by_loop.setdefault(fut.get_loop(), []).append(item)
        elif fut is not None:
            if item[2] is None:
                fut.set_result(item[1])
            else:
                fut.set_exception(item[2])
    for loop, items in by_loop.items():
        with contextlib.suppress(RuntimeError):  # that loop is closed: nobody waits
            loop.call_soon_threadsafe(_settle, items)


def _settle(items: _Done) -> None:
    for fut, result, error in items:
        if not isinstance(fut, asyncio.Future) or fut.done():  # done: its waiter gave up
            continue
        if error is None:
            fut.set_result(result)
        else:
            fut.set_exception(error)
