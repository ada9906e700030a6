"""``POST /api/v1/tasks:batch`` (all or nothing, in order, one commit) and a task's own
``late_policy``."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from tests.service.conftest import Service, open_service

GOTO = {"kind": "goto", "target": {"x": 4.0, "y": 2.0}}


async def test_a_batch_is_created_in_order_and_committed_together(
    svc: Service, tmp_path: Path
) -> None:
    bodies = [{**GOTO, "label": f"b{i}"} for i in range(3)] + [
        {"kind": "find", "object": "green-cup"}
    ]
    r = await svc.client.post("/api/v1/tasks:batch", json=bodies)
    assert r.status_code == 201, r.text
    created = r.json()
    assert [t["label"] for t in created[:3]] == ["b0", "b1", "b2"] and created[3]["kind"] == "find"
    conn = sqlite3.connect(tmp_path / "abbra.db")
    ids = {row[0] for row in conn.execute("SELECT id FROM tasks")}
    conn.close()
    assert ids == {t["id"] for t in created}
    listed = await svc.client.get("/api/v1/tasks")
    assert [t["id"] for t in listed.json()] == [t["id"] for t in created]
    await svc.cycles(1)
    auction = (await svc.client.get("/api/v1/auctions/latest")).json()["drive"]
    assert {b["task"] for b in auction["bids"]} >= {t["id"] for t in created[:3]}


async def test_one_bad_body_refuses_the_whole_batch_naming_its_index(svc: Service) -> None:
    good = [{**GOTO, "label": f"g{i}"} for i in range(3)]
    in_a_wall = [*good, {"kind": "goto", "target": {"x": 8, "y": 3}}, GOTO]
    r = await svc.client.post("/api/v1/tasks:batch", json=in_a_wall)
    assert r.status_code == 422 and r.json()["field"] == "[3].target", r.text
    no_target = await svc.client.post("/api/v1/tasks:batch", json=[GOTO, {"kind": "goto"}])
    assert no_target.status_code == 422 and no_target.json()["field"] == "[1].target"
    assert no_target.json()["detail"] == "[1].target: kind 'goto' needs a target {x, y}"
    bad_shape = await svc.client.post("/api/v1/tasks:batch", json=[GOTO, GOTO, {"kind": "fly"}])
    assert bad_shape.status_code == 422 and bad_shape.json()["field"] == "[2].kind"
    assert (await svc.client.post("/api/v1/tasks:batch", json=[])).status_code == 422
    assert (await svc.client.post("/api/v1/tasks:batch", json=GOTO)).status_code == 422
    await svc.cycles(2)
    listed = await svc.client.get("/api/v1/tasks")
    assert listed.json() == [] and listed.headers["x-total-count"] == "0"


async def test_a_refused_batch_plans_no_paths(svc: Service) -> None:
    """Every request is validated before any path sweep: a bad last body costs no planning
    for the good ones before it (a sweep takes milliseconds; a batch may hold 1,000)."""
    oracle = svc.loop.library.oracle
    points = [(3.0 + 0.5 * i, 2.0) for i in range(4)]
    good = [{"kind": "goto", "target": {"x": x, "y": y}} for x, y in points]
    in_a_wall = {"kind": "goto", "target": {"x": 8, "y": 3}}
    r = await svc.client.post("/api/v1/tasks:batch", json=[*good, in_a_wall])
    assert r.status_code == 422 and r.json()["field"] == "[4].target", r.text
    assert not any(oracle.has_field(x, y) for x, y in points)
    r = await svc.client.post("/api/v1/tasks:batch", json=good)
    assert r.status_code == 201, r.text
    assert all(oracle.has_field(x, y) for x, y in points)


async def test_the_library_lets_go_of_a_batch_in_the_cycle_it_ends(svc: Service) -> None:
    """Ended goals leave the behavior library with the arbiter, not at its next sweep: a
    batch of hopeless tasks would otherwise keep its goals and drives alive for a second."""
    hopeless = {**GOTO, "deadline_s": 0.01, "constraint": "critical"}
    r = await svc.client.post("/api/v1/tasks:batch", json=[hopeless] * 5)
    assert r.status_code == 201, r.text
    ids = {t["id"] for t in r.json()}
    kept = svc.loop.library._entries  # what it keeps of each goal it built
    assert ids <= kept.keys()
    await svc.cycles(1)
    assert {svc.task(i).status for i in ids} == {"missed"}
    assert not ids & kept.keys()


async def test_a_batch_over_the_limit_is_refused(tmp_path: Path) -> None:
    async with open_service(tmp_path, max_batch_tasks=3) as svc:
        r = await svc.client.post("/api/v1/tasks:batch", json=[GOTO] * 4)
        assert r.status_code == 422 and r.json()["field"] == "body"
        assert "limit of 3" in r.json()["detail"]
        assert (await svc.client.post("/api/v1/tasks:batch", json=[GOTO] * 3)).status_code == 201


async def test_a_retried_batch_with_its_key_gives_the_same_tasks(svc: Service) -> None:
    headers = {"Idempotency-Key": "batch-7"}
    bodies = [{**GOTO, "label": "a"}, {**GOTO, "label": "b"}]
    first = await svc.client.post("/api/v1/tasks:batch", json=bodies, headers=headers)
    again = await svc.client.post("/api/v1/tasks:batch", json=bodies, headers=headers)
    assert again.status_code == 201 and again.headers["idempotent-replayed"] == "true"
    assert [t["id"] for t in again.json()] == [t["id"] for t in first.json()]
    other = await svc.client.post("/api/v1/tasks:batch", json=bodies[:1], headers=headers)
    assert other.status_code == 409


async def test_a_task_keeps_its_own_late_policy(svc: Service) -> None:
    far = {"kind": "goto", "target": {"x": 18, "y": 12}, "deadline_s": 2, "constraint": "critical"}
    escalate = (await svc.post({**far, "late_policy": "escalate", "label": "esc"})).json()
    assert escalate["late_policy"] == "escalate"
    await svc.cycles(200)  # 10 s: far past its deadline
    still = (await svc.client.get(f"/api/v1/tasks/{escalate['id']}")).json()
    assert still["status"] == "active" and still["late"] is True  # phase 2: it keeps bidding
    await svc.run_until(lambda: svc.task(escalate["id"]).finished)
    done = (await svc.client.get(f"/api/v1/tasks/{escalate['id']}")).json()
    assert done["status"] == "completed" and done["late"] is True
    back = {**far, "target": {"x": 2, "y": 2}, "label": "drop"}  # as far, from where it is
    dropped = (await svc.post(back)).json()  # the server's default policy: drop
    assert dropped["late_policy"] == "drop"
    await svc.cycles(5)
    assert (await svc.client.get(f"/api/v1/tasks/{dropped['id']}")).json()["status"] == "missed"
