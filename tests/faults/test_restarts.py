"""Restarts and crashes of a real server (issue 16, marked slow): an e-stop is a latch that
survives SIGTERM and kill -9, the robot clock never goes back, and a kill -9 in the middle of
a burst of submissions loses no acknowledged task (with and without Idempotency-Key)."""

from __future__ import annotations

import signal
import threading
import time
import uuid
from pathlib import Path

import httpx
import pytest

from tests.faults.conftest import Server, start

pytestmark = pytest.mark.slow

FAR = {"kind": "goto", "target": {"x": 18.0, "y": 12.0}, "deadline_s": 3600}


def robot(server: Server) -> dict:
    r = httpx.get(f"{server.url}/api/v1/robot", timeout=30)
    assert r.status_code == 200
    body: dict = r.json()
    return body


def robot_t(server: Server) -> float:
    t = httpx.get(f"{server.url}/api/v1/time", timeout=30).json()["t"]
    assert isinstance(t, float | int)
    return float(t)


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL])
def test_an_estop_survives_a_restart_until_released(
    tmp_path: Path, servers: list[Server], how: int
) -> None:
    db = tmp_path / "abbra.db"
    first = start(servers, db, "--speed", "10")
    assert httpx.post(f"{first.url}/api/v1/robot/estop", timeout=30).status_code == 200
    assert httpx.post(f"{first.url}/api/v1/tasks", json=FAR, timeout=30).status_code == 201
    first.stop(how)

    again = start(servers, db, "--speed", "10")
    before = robot(again)
    assert before["mode"] == "estopped"
    deadline = time.monotonic() + 30
    while robot_t(again) < before["t"] + 5.0:  # five robot seconds with a task to do
        assert time.monotonic() < deadline, "the robot clock did not advance"
        time.sleep(0.05)
    after = robot(again)
    assert after["mode"] == "estopped"
    assert after["velocity"]["linear"] == pytest.approx(0.0, abs=1e-6)
    assert after["pose"]["x"] == pytest.approx(before["pose"]["x"], abs=0.02)
    assert after["pose"]["y"] == pytest.approx(before["pose"]["y"], abs=0.02)

    assert httpx.post(f"{again.url}/api/v1/robot/release", timeout=30).status_code == 200
    assert robot(again)["mode"] == "running"
    again.stop()
    third = start(servers, db, "--speed", "10")
    assert robot(third)["mode"] == "running"  # the release was stored too


def test_the_robot_clock_keeps_going_across_restarts(tmp_path: Path, servers: list[Server]) -> None:
    db = tmp_path / "abbra.db"
    first = start(servers, db, "--speed", "20")
    deadline = time.monotonic() + 30
    while robot_t(first) < 10.0:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    t_before = robot_t(first)
    first.stop(signal.SIGKILL)
    again = start(servers, db, "--speed", "20")
    assert robot_t(again) >= t_before - 1.0  # at most the last unsaved second is lost
    again.stop()
    third = start(servers, db, "--speed", "20")
    assert robot_t(third) >= t_before


@pytest.mark.parametrize("keyed", [False, True])
def test_kill_9_in_a_burst_loses_no_acknowledged_task(
    tmp_path: Path, servers: list[Server], keyed: bool
) -> None:
    db = tmp_path / "abbra.db"
    server = start(servers, db)
    acked: dict[str, str] = {}  # idempotency key (or label) -> task id
    tried: list[str] = []
    stop = threading.Event()

    def burst(worker: int) -> None:
        with httpx.Client(base_url=server.url, timeout=5) as http:
            for n in range(2000):
                if stop.is_set():
                    return
                name = f"w{worker}-{n}-{uuid.uuid4().hex[:6]}"
                tried.append(name)
                headers = {"Idempotency-Key": name} if keyed else {}
                try:
                    r = http.post("/api/v1/tasks", json={**FAR, "label": name}, headers=headers)
                except httpx.HTTPError:
                    return  # the server died under us
                if r.status_code == 201:
                    acked[name] = r.json()["id"]

    workers = [threading.Thread(target=burst, args=(i,)) for i in range(4)]
    for w in workers:
        w.start()
    deadline = time.monotonic() + 30
    while len(acked) < 150 and time.monotonic() < deadline:
        time.sleep(0.01)
    server.stop(signal.SIGKILL)
    stop.set()
    for w in workers:
        w.join(timeout=30)
    assert len(acked) >= 150, "the burst never got going"

    again = start(servers, db)
    with httpx.Client(base_url=again.url, timeout=30) as http:
        listed = http.get("/api/v1/tasks", params={"limit": 10000}).json()
        ids = {t["id"] for t in listed}
        lost = {name for name, task_id in acked.items() if task_id not in ids}
        assert not lost, f"{len(lost)} acknowledged tasks lost: {sorted(lost)[:5]}"
        if keyed:  # a retry of any key, acknowledged or not, answers one task, never two
            for name in tried[-20:] + list(acked)[:20]:
                r = http.post(
                    "/api/v1/tasks", json={**FAR, "label": name}, headers={"Idempotency-Key": name}
                )
                assert r.status_code in (200, 201), r.text
                if name in acked:
                    assert r.json()["id"] == acked[name]
            labels = [t["label"] for t in http.get("/api/v1/tasks", params={"limit": 10000}).json()]
            assert len(labels) == len(set(labels))
