"""The store failing under a running service (issue 16): a writer that raises (disk I/O
error, disk full) and a read-only database. POSTs answer 503 with a body naming the store,
nothing is acknowledged that is not stored, the loop keeps cycling, the robot stays safe, and
POSTs succeed again once the store works.

In-process, on a simulated clock (``open_service``): the fault is injected into the store's
own writer thread, so the real path ControlLoop._submit -> TaskTable.committed -> Unavailable
-> 503 is the one exercised.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

import app.store as store_module
from app.robot.driver import STOP, DriveCommand
from app.store_unsaved import BACKOFF
from tests.service.conftest import Service, open_service

GOTO = {"kind": "goto", "target": {"x": 10.0, "y": 7.0}, "label": "far"}


def moving(cmd: object) -> bool:
    return isinstance(cmd, DriveCommand) and (cmd.linear_mps != 0 or cmd.angular_radps != 0)


@contextmanager
def failing_writer(monkeypatch: pytest.MonkeyPatch, message: str) -> Iterator[None]:
    """Every row the writer thread writes raises ``sqlite3.OperationalError(message)``."""
    real = store_module.write_rows

    def broken(conn: sqlite3.Connection, tasks: Any, events: Any, meta: Any = ()) -> None:
        if tasks or events or meta:
            raise sqlite3.OperationalError(message)
        real(conn, tasks, events, meta)

    monkeypatch.setattr(store_module, "write_rows", broken)
    try:
        yield
    finally:
        monkeypatch.setattr(store_module, "write_rows", real)


@contextmanager
def read_only(svc: Service) -> Iterator[None]:
    """The writer's connection refuses every write ("attempt to write a readonly database")."""
    store = svc.loop.store
    store.submit(lambda c: c.execute("PRAGMA query_only=ON")).result(timeout=10)
    try:
        yield
    finally:
        store.submit(lambda c: c.execute("PRAGMA query_only=OFF")).result(timeout=10)


async def outage(svc: Service, acked: list[str], refused: list[str], n: int) -> None:
    """``n`` POSTs (with and without Idempotency-Key) during the outage: each is refused with
    a 503 naming the store, and the loop keeps cycling with the robot safe."""
    for i in range(n):
        headers = {"Idempotency-Key": f"outage-{i}"} if i % 2 else {}
        label = f"refused-{len(refused)}"
        r = await svc.post({**GOTO, "label": label}, headers=headers)
        assert r.status_code == 503, r.text
        body = r.json()
        assert body["detail"].startswith("store:"), body
        refused.append(label)
        before = svc.loop.cycles
        await svc.cycles(2)
        assert svc.loop.cycles == before + 2
    assert acked  # the task acknowledged before the outage is still the loop's
    assert all(svc.loop.table.get(t) is not None for t in acked)


async def recovered(svc: Service, acked: list[str], refused: list[str]) -> None:
    """POSTs succeed again; every 201'd task is in the store and no 503'd one is."""
    for i in range(3):
        r = await svc.post({**GOTO, "label": f"after-{i}"}, headers={"Idempotency-Key": f"a{i}"})
        assert r.status_code == 201, r.text
        acked.append(r.json()["id"])
    # A key refused during the outage is free again: its retry is a fresh, stored task.
    r = await svc.post({**GOTO, "label": "retried"}, headers={"Idempotency-Key": "outage-1"})
    assert r.status_code == 201, r.text
    acked.append(r.json()["id"])
    await svc.cycles(3)
    stored = svc.loop.store.load()
    ids = {t.data["id"] for t in stored}
    labels = {t.data.get("label") for t in stored}
    assert set(acked) <= ids
    assert not labels & set(refused)
    listed = (await svc.client.get("/api/v1/tasks", params={"limit": 100})).json()
    assert not {t.get("label") for t in listed} & set(refused)


@pytest.mark.parametrize("message", ["disk I/O error", "database or disk is full"])
async def test_a_failing_writer_refuses_with_503_and_recovers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, message: str
) -> None:
    async with open_service(tmp_path) as svc:
        r = await svc.post(GOTO)
        assert r.status_code == 201
        acked, refused = [r.json()["id"]], []
        await svc.cycles(5)
        assert moving(svc.driver.writes[-1]["drive"])
        with failing_writer(monkeypatch, message):
            await outage(svc, acked, refused, 4)
            r = await svc.post({**GOTO, "label": "refused-msg"})
            assert r.status_code == 503 and message in r.json()["detail"]
            refused.append("refused-msg")
            # The robot stays safe: an e-stop during the outage still zeroes the velocity
            # (its latch cannot be saved, but the stop holds) and the loop goes on.
            assert (await svc.client.post("/api/v1/robot/estop")).status_code in (200, 202)
            await svc.cycles(3)
            assert svc.loop.mode == "estopped"
            assert all(w["drive"] == STOP for w in svc.driver.writes[-3:])
        assert (await svc.client.post("/api/v1/robot/release")).status_code in (200, 202)
        await svc.cycles(2)
        assert svc.loop.mode == "running"
        await recovered(svc, acked, refused)


async def test_a_read_only_database_refuses_with_503_and_recovers(tmp_path: Path) -> None:
    async with open_service(tmp_path) as svc:
        r = await svc.post(GOTO)
        assert r.status_code == 201
        acked, refused = [r.json()["id"]], []
        await svc.cycles(5)
        with read_only(svc):
            await outage(svc, acked, refused, 4)
            r = await svc.post({**GOTO, "label": "refused-ro"})
            assert r.status_code == 503 and "readonly" in r.json()["detail"]
            refused.append("refused-ro")
            await svc.cycles(3)
            assert moving(svc.driver.writes[-1]["drive"])  # the accepted task still runs
        await recovered(svc, acked, refused)


async def test_changes_made_during_an_outage_reach_the_store_after_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A task that completes, and one cancelled, while the store fails: the loop's own rows
    are written once it works again, so a restart would not bring either back to life."""
    async with open_service(tmp_path) as svc:
        near = (await svc.post({**GOTO, "target": {"x": 3.0, "y": 2.0}, "label": "near"})).json()
        later = (await svc.post({**GOTO, "label": "later"})).json()
        await svc.cycles(2)
        with failing_writer(monkeypatch, "disk I/O error"):
            r = await svc.client.delete(f"/api/v1/tasks/{later['id']}")
            assert r.status_code == 503 and r.json()["detail"].startswith("store:")
            await svc.run_until(lambda: svc.task(near["id"]).status == "completed")
        # Written again within the retry's backoff (at most BACKOFF cycles).
        await svc.run_until(lambda: not svc.loop.store.unsaved, max_cycles=BACKOFF + 1)
        saved = {t.data["id"]: t for t in svc.loop.store.load()}
        assert saved[near["id"]].data["status"] == "completed"
        assert saved[later["id"]].data["status"] == "cancelled"
        kinds = [e["kind"] for e in saved[near["id"]].events]
        assert kinds[-1] == "completed" and len(kinds) == len(svc.task(near["id"]).events)
