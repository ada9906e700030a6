"""What the store could not commit during an outage is written once it works again, in
bounded memory (issue 16): the e-stop latch and its release (a restart after the store came
back keeps the latest), and the loop's task rows, one entry per task however long the
outage (``app.store_unsaved``), with a hard limit that is counted and logged.

In-process, on a simulated clock (``open_service``); the outage is a read-only database or
a writer that raises, as in ``test_store_faults``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

import app.store as store_module
from app.robot.driver import STOP
from app.runtime.latches import ESTOP_KEY
from app.runtime.state import CycleState
from app.runtime.taskrecord import TaskRecord
from app.store import Store
from app.store_unsaved import BACKOFF
from tests.faults.test_store_faults import GOTO, failing_writer, moving, read_only
from tests.service.conftest import Service, open_service


async def health_store(svc: Service) -> dict[str, Any]:
    r = await svc.client.get("/healthz")
    assert r.status_code == 200, r.text
    store: dict[str, Any] = r.json()["store"]
    return store


async def scrape(svc: Service, name: str) -> float:
    text = (await svc.client.get("/metrics")).text
    found = re.search(rf"^{re.escape(name)} (\S+)$", text, re.M)
    assert found is not None, name
    return float(found.group(1))


async def caught_up(svc: Service) -> None:
    """The store works again: what it missed is written within the retry's backoff (the
    task rows wait at most ``BACKOFF`` of the loop's writes while retries fail)."""
    await svc.run_until(lambda: not svc.loop.store.unsaved, max_cycles=BACKOFF + 1)
    await svc.cycles(1)  # the next state reports it (/healthz reads the published state)


async def stored_latch(svc: Service) -> str | None:
    return await asyncio.to_thread(svc.loop.store.get_meta, ESTOP_KEY)


async def test_an_estop_during_an_outage_is_saved_once_the_store_works_and_survives_a_restart(
    tmp_path: Path,
) -> None:
    async with open_service(tmp_path) as svc:
        assert (await svc.post(GOTO)).status_code == 201
        await svc.cycles(5)
        assert moving(svc.driver.writes[-1]["drive"])
        with read_only(svc):
            r = await svc.client.post("/api/v1/robot/estop")
            assert r.status_code == 200 and r.json()["mode"] == "estopped"  # the stop holds
            await svc.cycles(5)
            assert all(w["drive"] == STOP for w in svc.driver.writes[-5:])
            store = await health_store(svc)
            assert store["estop_saved"] is False and store["unsaved"] >= 1
            assert await scrape(svc, "abbra_estop_unsaved") == 1.0
            assert await stored_latch(svc) != "1"
        await svc.cycles(2)  # the store works again: the loop's next write carries the latch
        assert await stored_latch(svc) == "1"
        assert (await health_store(svc))["estop_saved"] is True
        assert await scrape(svc, "abbra_estop_unsaved") == 0.0
    async with open_service(tmp_path) as again:
        assert again.loop.mode == "estopped"
        await again.cycles(3)
        assert all(w["drive"] == STOP for w in again.driver.writes[-3:])


async def test_a_release_during_an_outage_is_saved_once_the_store_works(tmp_path: Path) -> None:
    """The release is not lost either (while unsaved, a restart would come back stopped:
    the safe side, reported); the newest of several changes during the outage wins."""
    async with open_service(tmp_path) as svc:
        assert (await svc.post(GOTO)).status_code == 201
        assert (await svc.client.post("/api/v1/robot/estop")).status_code == 200
        await svc.cycles(2)
        assert await stored_latch(svc) == "1"
        with read_only(svc):
            assert (await svc.client.post("/api/v1/robot/release")).status_code == 200
            assert (await svc.client.post("/api/v1/robot/estop")).status_code == 200
            assert (await svc.client.post("/api/v1/robot/release")).status_code == 200
            await svc.cycles(5)
            assert svc.loop.mode == "running" and moving(svc.driver.writes[-1]["drive"])
            assert (await health_store(svc))["estop_saved"] is False
            assert await stored_latch(svc) == "1"  # what a restart now would come back to
        await svc.cycles(2)
        assert await stored_latch(svc) == "0"
        assert (await health_store(svc))["estop_saved"] is True
    async with open_service(tmp_path) as again:
        assert again.loop.mode == "running"


SPOTS = [(3.0, 2.0), (4.0, 2.5), (3.0, 3.5), (2.0, 3.0), (4.0, 4.0), (2.5, 2.0)]
"""Reachable targets close to the start, so every task completes in a few cycles."""


async def post_tasks(svc: Service, n: int, spots: int = len(SPOTS)) -> list[str]:
    """``n`` gotos to the first ``spots`` of :data:`SPOTS` (those to one spot complete in
    the same cycle)."""
    ids = []
    targets = [{"x": SPOTS[i % spots][0], "y": SPOTS[i % spots][1]} for i in range(n)]
    for i, target in enumerate(targets):
        r = await svc.post({"kind": "goto", "target": target, "label": f"t{i}"})
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    return ids


def track(svc: Service) -> dict[str, TaskRecord]:
    """Every task's latest record as the loop published it (also once evicted from the
    loop's bounded recent cache)."""
    latest: dict[str, TaskRecord] = {}

    def note(state: CycleState) -> None:
        latest.update((ev.task.id, ev.task) for ev in state.events)

    svc.loop.add_listener(note)
    return latest


@contextmanager
def failing_writes(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[int]]:
    """Every write of rows fails ("database or disk is full"); yields the number of task
    rows of each failed write."""
    tries: list[int] = []
    real = store_module.write_rows

    def broken(conn: sqlite3.Connection, tasks: Any, events: Any, meta: Any = ()) -> None:
        if tasks or events or meta:
            tries.append(len(tasks))
            raise sqlite3.OperationalError("database or disk is full")
        real(conn, tasks, events, meta)

    monkeypatch.setattr(store_module, "write_rows", broken)
    try:
        yield tries
    finally:
        monkeypatch.setattr(store_module, "write_rows", real)


@pytest.mark.parametrize(
    ("recent", "spots"), [(3, 6), (50, 6), (3, 1)], ids=["evicted", "held", "together"]
)
async def test_a_long_outage_keeps_one_entry_per_task_and_the_store_catches_up(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, recent: int, spots: int
) -> None:
    """Tasks complete (many events each) while the writer fails for hundreds of cycles:
    the unsaved writes stay at most one per task, retried ever more seldom, and once the
    store works it holds every task's latest status and whole event log, also of tasks the
    loop no longer keeps in its recent cache (``recent`` 3 of 12), even those evicted in
    the cycle they completed in (``together``: all 12 complete at once)."""
    n = 12
    async with open_service(tmp_path, recent_tasks=recent) as svc:
        latest = track(svc)
        ids = await post_tasks(svc, n, spots)
        await svc.cycles(1)
        retained: list[int] = []
        with failing_writes(monkeypatch) as tries:
            await svc.run_until(lambda: all(latest[i].finished for i in ids))
            before = len(tries)
            for _ in range(10):  # and the outage goes on
                await svc.cycles(50)
                retained.append(len(svc.loop.store.unsaved))
            assert max(retained) <= n, retained
            # 500 idle cycles: retried after ever longer waits (and after each robot
            # second's clock write, which commits in this simulation), not 500 times.
            assert 0 < len(tries) - before <= 500 // 5
            assert await scrape(svc, "abbra_store_unsaved") == retained[-1]
            assert (await health_store(svc))["unsaved_tasks"] == n
            assert sum(len(latest[i].events) for i in ids) > 3 * n  # events were made
        await caught_up(svc)
        assert (await health_store(svc))["unsaved"] == 0
        saved = {t.data["id"]: t for t in svc.loop.store.load()}
        for task_id in ids:
            assert saved[task_id].data["status"] == latest[task_id].status == "completed"
            assert saved[task_id].events == list(latest[task_id].events)
        held = sum(svc.loop.table.get(i) is not None for i in ids)
        assert held == min(n, recent)  # the others were evicted meanwhile: saved all the same


async def test_past_the_limit_the_oldest_unsaved_tasks_are_dropped_counted_and_logged(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    n, limit = 12, 5
    async with open_service(tmp_path, recent_tasks=3, store_unsaved_limit=limit) as svc:
        latest = track(svc)
        ids = await post_tasks(svc, n)
        await svc.cycles(1)
        with (
            caplog.at_level(logging.ERROR, "abbra.store"),
            failing_writer(monkeypatch, "disk I/O error"),
        ):
            await svc.run_until(lambda: all(latest[i].finished for i in ids))
            await svc.cycles(20)
            assert len(svc.loop.store.unsaved) <= limit
        dropped = await scrape(svc, "abbra_store_unsaved_dropped_total")
        assert dropped >= n - limit
        assert (await health_store(svc))["dropped"] == dropped
        assert any("dropped at the limit of 5" in r.getMessage() for r in caplog.records)
        await caught_up(svc)
        saved = {t.data["id"]: t.data["status"] for t in svc.loop.store.load()}
        # The tasks the loop still holds were kept and are saved; the service goes on.
        held = [i for i in ids if svc.loop.table.get(i) is not None]
        assert len(held) == 3 and all(saved[i] == "completed" for i in held)
        assert len(svc.loop.store.unsaved) == 0
        assert (await svc.post(GOTO)).status_code == 201


async def test_a_shutdown_right_after_the_store_works_again_writes_what_was_unsaved(
    tmp_path: Path,
) -> None:
    """The retries are backing off when the store comes back and the service stops at once:
    closing, the store writes what is unsaved all the same."""
    n = 6
    async with open_service(tmp_path) as svc:
        latest = track(svc)
        ids = await post_tasks(svc, n)
        await svc.cycles(1)
        with read_only(svc):
            await svc.run_until(lambda: all(latest[i].finished for i in ids))
            await svc.cycles(200)
            assert svc.loop.store.unsaved.tasks == n
    store = Store(tmp_path / "abbra.db")
    store.open()
    try:
        saved = {t.data["id"]: t for t in store.load()}
    finally:
        store.close()
    for task_id in ids:
        assert saved[task_id].data["status"] == latest[task_id].status == "completed"
        assert saved[task_id].events == list(latest[task_id].events)


async def test_an_estop_the_store_never_saved_survives_a_restart_during_the_outage(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    async with contextlib.AsyncExitStack() as stack:
        svc = await stack.enter_async_context(open_service(tmp_path))
        assert (await svc.post(GOTO)).status_code == 201
        await svc.cycles(5)
        assert moving(svc.driver.writes[-1]["drive"])
        with failing_writer(monkeypatch, "disk I/O error"):
            r = await svc.client.post("/api/v1/robot/estop")
            assert r.status_code == 200 and r.json()["mode"] == "estopped"
            await svc.cycles(3)
            assert (await health_store(svc))["estop_saved"] is False
            await stack.aclose()  # the service stops while nothing can be written
    with sqlite3.connect(tmp_path / "abbra.db") as db:  # the store never got the latch ...
        row = db.execute("SELECT value FROM meta WHERE key = ?", (ESTOP_KEY,)).fetchone()
    assert row is None or row[0] != "1"
    async with open_service(tmp_path) as again:  # ... the latch file kept it
        assert again.loop.mode == "estopped"
        await again.cycles(3)
        assert all(w["drive"] == STOP for w in again.driver.writes[-3:])
