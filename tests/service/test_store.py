"""The SQLite store: WAL, committed before 201, restart restores tasks on the new clock."""

from __future__ import annotations

import asyncio
import sqlite3
import threading
from datetime import timedelta
from pathlib import Path

from app.store import Store
from tests.service.conftest import EPOCH, open_service

GOTO = {"kind": "goto", "target": {"x": 10.0, "y": 7.0}}


async def test_an_accepted_task_is_on_disk_before_the_answer(tmp_path: Path) -> None:
    async with open_service(tmp_path) as svc:
        task = (await svc.post({**GOTO, "label": "durable"})).json()
        # A second connection (another process would see the same) finds it already.
        conn = sqlite3.connect(tmp_path / "abbra.db")
        row = conn.execute("SELECT status FROM tasks WHERE id = ?", (task["id"],)).fetchone()
        events = conn.execute("SELECT seq FROM events WHERE task_id = ?", (task["id"],)).fetchall()
        mode = conn.execute("PRAGMA journal_mode").fetchone()[0]
        conn.close()
        assert row == ("queued",) and events == [(1,)] and mode == "wal"


async def test_restart_restores_unfinished_tasks_and_keeps_finished_ones(tmp_path: Path) -> None:
    async with open_service(tmp_path) as a:
        done = (await a.post({"kind": "goto", "target": {"x": 3, "y": 2}, "label": "done"})).json()
        await a.run_until(lambda: a.task(done["id"]).finished)
        pending = (await a.post({**GOTO, "deadline_s": 600, "label": "pending"})).json()
        cancelled = (await a.post({**GOTO, "label": "gone"})).json()
        await a.client.delete(f"/api/v1/tasks/{cancelled['id']}")
        await a.cycles(3)
        before = {t["id"]: t for t in (await a.client.get("/api/v1/tasks")).json()}
        events_before = (await a.client.get(f"/api/v1/tasks/{pending['id']}/events")).json()
    async with open_service(tmp_path, epoch=EPOCH + timedelta(seconds=60)) as b:
        after = {t["id"]: t for t in (await b.client.get("/api/v1/tasks")).json()}
        assert set(after) == set(before)
        assert after[done["id"]]["status"] == "completed"
        assert after[cancelled["id"]]["status"] == "cancelled"
        restored = after[pending["id"]]
        t_stop = a.loop.clock.now()
        assert b.loop.clock.now() == t_stop  # the robot clock goes on from where it stopped
        assert restored["status"] == "active"
        assert restored["deadline_at"] == pending["deadline_at"]
        events = (await b.client.get(f"/api/v1/tasks/{pending['id']}/events")).json()
        assert events[: len(events_before)] == events_before
        assert events[-1]["kind"] == "restored" and events[-1]["seq"] == len(events_before) + 1
        await b.cycles(1)
        auctions = (await b.client.get("/api/v1/auctions/latest")).json()
        assert auctions["drive"]["winner_task"] == pending["id"]
        # A minute later on the wall: the deadline kept its instant, so 60 s less are left.
        assert restored["deadline_t"] - t_stop == before[pending["id"]]["deadline_t"] - 60.0
        assert b.loop.table.next_ord > 3


async def test_a_deadline_that_passed_while_down_ends_missed(tmp_path: Path) -> None:
    async with open_service(tmp_path) as a:
        task = (await a.post({**GOTO, "deadline_s": 30, "label": "soon"})).json()
        soft = await a.post({**GOTO, "deadline_s": 30, "constraint": "preferred"})
    later = EPOCH + timedelta(hours=1)
    async with open_service(tmp_path, epoch=later) as b:
        got = (await b.client.get(f"/api/v1/tasks/{task['id']}")).json()
        assert got["status"] == "missed" and got["late"] is True
        events = (await b.client.get(f"/api/v1/tasks/{task['id']}/events")).json()
        assert events[-1]["kind"] == "missed" and "down" in events[-1]["detail"]
        preferred = (await b.client.get(f"/api/v1/tasks/{soft.json()['id']}")).json()
        assert preferred["status"] == "queued" and preferred["late"] is True  # finishes late


def test_store_writes_in_order_and_survives_a_bad_job(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    store.open()
    data = {"id": "t1", "ord": 1, "status": "queued", "idempotency_key": None}
    store.save_task_nowait(data, {"seq": 1, "kind": "accepted"})

    def bad(c: sqlite3.Connection) -> None:
        c.execute("INSERT INTO nowhere VALUES (1)")

    failed = store.submit(bad)
    store.save_task_nowait({**data, "status": "active"}, {"seq": 2, "kind": "active"})
    store.set_meta_nowait("robot_wall", "2030-01-01T00:00:00Z")
    assert store.journal_mode == "wal"
    assert failed.exception() is not None and store.errors
    loaded = store.load()
    assert [t.data["status"] for t in loaded] == ["active"]
    assert [e["seq"] for e in loaded[0].events] == [1, 2]
    assert store.get_meta("robot_wall") == "2030-01-01T00:00:00Z"
    store.close()


async def test_a_bad_job_in_a_batch_fails_alone_and_the_waiters_all_hear(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    store.open()
    gate = threading.Event()
    blocked = store.submit(lambda c: gate.wait(5.0))  # holds the writer: the rest is one batch

    def bad(c: sqlite3.Connection) -> None:
        c.execute("INSERT INTO nowhere VALUES (1)")

    rows = [{"id": f"t{k}", "ord": k, "status": "queued", "idempotency_key": None} for k in (1, 2)]
    waits = [
        asyncio.ensure_future(store.insert_task(rows[0], {"seq": 1, "kind": "accepted"})),
        asyncio.ensure_future(store.run(bad)),
        asyncio.ensure_future(store.insert_task(rows[1], {"seq": 1, "kind": "accepted"})),
    ]
    await asyncio.sleep(0)  # every job is queued behind the blocked one
    gate.set()
    outcomes = await asyncio.gather(*waits, return_exceptions=True)
    await asyncio.to_thread(blocked.result, 5.0)
    assert outcomes[0] is None and outcomes[2] is None
    assert isinstance(outcomes[1], sqlite3.OperationalError)
    assert [t.data["id"] for t in store.load()] == ["t1", "t2"]
    assert store.batches >= 2 and len(store.errors) == 1
    store.close()


async def test_a_row_that_breaks_a_constraint_fails_alone_in_its_batch(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.db")
    store.open()
    gate = threading.Event()
    blocked = store.submit(lambda c: gate.wait(5.0))
    rows = [
        {"id": "a", "ord": 1, "status": "queued", "idempotency_key": "k"},
        {"id": "b", "ord": 2, "status": "queued", "idempotency_key": "k"},  # the same key
        {"id": "c", "ord": 3, "status": "queued", "idempotency_key": None},
    ]
    waits = [
        asyncio.ensure_future(store.insert_task(r, {"seq": 1, "kind": "accepted"})) for r in rows
    ]
    await asyncio.sleep(0)
    gate.set()
    outcomes = await asyncio.gather(*waits, return_exceptions=True)
    await asyncio.to_thread(blocked.result, 5.0)
    assert outcomes[0] is None and outcomes[2] is None
    assert isinstance(outcomes[1], sqlite3.IntegrityError)
    loaded = store.load()
    assert [t.data["id"] for t in loaded] == ["a", "c"]
    assert [len(t.events) for t in loaded] == [1, 1]
    store.close()
