"""Winner changes go to the store's table and come back by time and resource."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from app.recording.winners import WinnerLog
from app.store import Store


@pytest.fixture
def store(tmp_path: Path) -> Iterator[Store]:
    s = Store(tmp_path / "w.db")
    s.open()
    yield s
    s.close()


def _feed(log: WinnerLog, t: float, holders: dict) -> None:
    labels = {"t1": "kitchen", "t2": "hall"}
    log.observe(t, log.changes(holders, labels.get, lambda r, b: b.split(":")[1]))


async def test_only_changes_are_kept_and_come_back_in_order(store: Store) -> None:
    log = WinnerLog(store)
    _feed(log, 0.0, {"drive": None, "camera": None})
    _feed(log, 0.05, {"drive": ("t1", "t1:goto"), "camera": None})
    _feed(log, 0.10, {"drive": ("t1", "t1:goto"), "camera": None})
    _feed(log, 2.0, {"drive": ("t2", "t2:visit"), "camera": ("t2", "t2:look")})
    _feed(log, 3.0, {"drive": None, "camera": ("t2", "t2:look")})
    got = await log.history()
    assert [(c["t"], c["resource"], c["task"], c["behavior"]) for c in got] == [
        (0.0, "drive", None, None),
        (0.0, "camera", None, None),
        (0.05, "drive", "kitchen", "goto"),
        (2.0, "drive", "hall", "visit"),
        (2.0, "camera", "hall", "look"),
        (3.0, "drive", None, None),
    ]
    drive = await log.history(since=1.0, resource="drive")
    assert [(c["t"], c["task"]) for c in drive] == [(2.0, "hall"), (3.0, None)]
    assert await log.history(since=5.0) == []


async def test_the_history_survives_a_restart(tmp_path: Path) -> None:
    first = Store(tmp_path / "r.db")
    first.open()
    _feed(WinnerLog(first), 1.0, {"drive": ("t1", "t1:goto")})
    first.close()
    again = Store(tmp_path / "r.db")
    again.open()
    try:
        log = WinnerLog(again)
        assert [(c["task"], c["task_id"]) for c in await log.history()] == [("kitchen", "t1")]
    finally:
        again.close()
