"""Fault tests with real processes: a nats-server on a free loopback port, ``abbra fleet``
and ``abbra agent`` children (simulated robots, ``--speed 5``), driven over HTTP.

* kill -9 an agent mid-run: its tasks are re-auctioned within seconds and completed by the
  others; the dead robot is shown lost; every task completes or is honestly missed, none is
  lost, each has its robot (the issue's independent check, with 30 tasks);
* kill -9 the fleet service: the agents finish what they have; restarted on the same store,
  the service has every accepted task and learns what happened while it was down;
* kill -9 and restart NATS: everyone reconnects and new tasks flow again.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from app.fleet.natsserver import NatsServer
from tests.fleet.harness import Procs, poll

pytestmark = pytest.mark.slow

FINAL = {"completed", "missed", "failed", "cancelled"}
POSES = {"r1": "2,2,0", "r2": "18,2,3.14", "r3": "2,12,0"}
#: Free spots of the default world (20 x 15 m, walls at x=8, y=7/9, x=14).
SPOTS = [(3.0, 3.0), (6.0, 5.0), (10.0, 3.0), (16.0, 4.0), (18.0, 5.5), (10.0, 10.0),
         (16.0, 9.0), (3.0, 11.0), (6.0, 13.0), (11.0, 13.0)]  # fmt: skip


@pytest.fixture
def procs(nats_server: NatsServer, tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path, nats_server.url)
    try:
        yield p
    finally:
        p.close()


def start_fleet(p: Procs, robots: dict[str, str] = POSES) -> None:
    p.fleet()
    for rid, pose in robots.items():
        p.agent(rid, pose)
    poll(lambda: p.alive() == set(robots), 90.0, "every robot alive in the fleet")


def submit(p: Procs, n: int, deadline_s: float) -> list[dict[str, Any]]:
    out = []
    for k in range(n):
        x, y = SPOTS[k % len(SPOTS)]
        body = {"kind": "goto", "target": {"x": x, "y": y}, "deadline_s": deadline_s,
                "label": f"t{k}"}  # fmt: skip
        r = p.post("/api/v1/tasks", body)
        assert r.status_code == 201, r.text
        out.append(r.json())
    return out


def finished(p: Procs, ids: set[str]) -> list[dict[str, Any]] | None:
    tasks = [t for t in p.tasks() if t["id"] in ids]
    return tasks if len(tasks) == len(ids) and all(t["status"] in FINAL for t in tasks) else None


def test_kill_an_agent_mid_run_its_tasks_move_and_every_task_ends_with_a_robot(
    procs: Procs,
) -> None:
    start_fleet(procs)
    created = submit(procs, 30, deadline_s=600.0)
    ids = {t["id"] for t in created}
    assert all(t["robot"] in POSES for t in created)
    victim = max(POSES, key=lambda r: sum(1 for t in created if t["robot"] == r))

    def victim_busy() -> bool:
        mine = [t for t in procs.tasks() if t["robot"] == victim]
        return any(t["status"] == "completed" for t in mine) and any(
            t["status"] not in FINAL for t in mine
        )

    poll(victim_busy, 60.0, f"{victim} done with one task and holding more")
    held = {t["id"] for t in procs.tasks() if t["robot"] == victim and t["status"] not in FINAL}
    procs.kill(victim)
    t_kill = time.monotonic()
    poll(lambda: victim not in procs.alive(), 10.0, f"{victim} shown lost")
    poll(
        lambda: all(procs.get(f"/api/v1/tasks/{i}")["robot"] != victim for i in held),
        10.0, f"{victim}'s tasks re-awarded",
    )  # fmt: skip
    moved_s = time.monotonic() - t_kill
    done = poll(lambda: finished(procs, ids), 180.0, "every task finished")
    assert moved_s < 10.0
    for task in done:
        assert task["robot"] in POSES, task
        assert task["status"] in ("completed", "missed"), task
    for tid in held:
        task = procs.get(f"/api/v1/tasks/{tid}")
        assert task["robot"] != victim
        moves = [e for e in procs.get(f"/api/v1/tasks/{tid}/events") if e["kind"] == "reassigned"]
        assert moves and moves[0]["from"] == victim and moves[-1]["to"] == task["robot"]
    lost = procs.get(f"/api/v1/robots/{victim}")
    assert lost["alive"] is False and lost["mode"] == "lost"


def test_kill_the_fleet_service_the_agents_finish_and_nothing_accepted_is_lost(
    procs: Procs,
) -> None:
    start_fleet(procs)
    ids = {t["id"] for t in submit(procs, 12, deadline_s=600.0)}
    procs.kill("fleet")
    procs.fleet()  # its start-up takes seconds: the agents work on without it meanwhile
    poll(lambda: procs.alive() == set(POSES), 60.0, "the robots seen by the new service")
    assert {t["id"] for t in procs.tasks()} >= ids
    done = poll(lambda: finished(procs, ids), 120.0, "every task finished")
    assert all(t["status"] == "completed" and t["robot"] in POSES for t in done)


def test_restart_nats_everyone_reconnects_and_tasks_flow_again(
    procs: Procs, nats_server: NatsServer
) -> None:
    start_fleet(procs)
    before = {t["id"] for t in submit(procs, 6, deadline_s=600.0)}
    nats_server.kill()
    poll(lambda: not procs.alive(), 10.0, "the service notices the robots are gone")
    nats_server.start()
    poll(lambda: procs.alive() == set(POSES), 30.0, "every robot back")
    after = {t["id"] for t in submit(procs, 6, deadline_s=600.0)}
    done = poll(lambda: finished(procs, before | after), 120.0, "every task finished")
    for t in done:
        assert t["status"] == "completed" and t["robot"] in POSES, (
            t,
            procs.get(f"/api/v1/tasks/{t['id']}/events"),
        )


def test_an_agent_killed_and_restarted_gets_its_unfinished_tasks_back(procs: Procs) -> None:
    start_fleet(procs, {"r1": POSES["r1"], "r2": POSES["r2"]})
    pinned = []
    for x, y in ((16.0, 4.0), (10.0, 10.0), (3.0, 11.0)):
        body = {"kind": "goto", "target": {"x": x, "y": y}, "robot": "r1"}
        r = procs.post("/api/v1/tasks", body)
        assert r.status_code == 201 and r.json()["robot"] == "r1"
        pinned.append(r.json()["id"])

    def received() -> bool:
        return all(
            any(e["kind"] == "received" for e in procs.get(f"/api/v1/tasks/{i}/events"))
            for i in pinned
        )

    poll(received, 30.0, "r1 has its pinned tasks")
    procs.kill("r1")
    procs.agent("r1", POSES["r1"])  # the same --db: its store has the tasks
    done = poll(lambda: finished(procs, set(pinned)), 120.0, "the pinned tasks finished")
    assert all(t["status"] == "completed" and t["robot"] == "r1" for t in done)
    kinds = [e["kind"] for e in procs.get(f"/api/v1/tasks/{pinned[-1]}/events")]
    assert "restored" in kinds
