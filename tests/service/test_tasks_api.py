"""The task endpoints in process: create, list/paging, get, events, cancel, idempotency."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.runtime.taskrecord import TaskRecord
from tests.service.conftest import Service, open_service

BODIES = {
    "goto": {"kind": "goto", "target": {"x": 4.0, "y": 2.0}, "deadline_s": 60, "label": "hall"},
    "visit": {"kind": "visit", "object": "blue-box"},
    "find": {"kind": "find", "object": "green-cup", "deadline_s": 300, "constraint": "preferred"},
    "pick": {"kind": "pick", "object": "red-ball", "requester": "ana"},
    "drop": {"kind": "drop", "target": {"x": 3.0, "y": 4.0}},
}


@pytest.mark.parametrize("kind", sorted(BODIES))
async def test_each_kind_is_accepted_with_an_estimate(svc: Service, kind: str) -> None:
    r = await svc.post(BODIES[kind])
    assert r.status_code == 201, r.text
    task = r.json()
    assert task["kind"] == kind
    assert task["status"] == "queued"
    assert set(task["estimate"]) == {"time_left_s", "feasible"}
    assert task["requested_at"].endswith("Z")
    assert r.headers["location"] == f"/api/v1/tasks/{task['id']}"
    for key in ("id", "label", "deadline_at", "constraint", "late", "completed_at"):
        assert key in task


async def test_create_answers_feasibility_and_time_left_for_a_goto(svc: Service) -> None:
    await svc.cycles(1)
    near = (await svc.post({"kind": "goto", "target": {"x": 6, "y": 2}, "deadline_s": 60})).json()
    assert near["estimate"]["time_left_s"] == pytest.approx(4.0, abs=0.5)
    assert near["estimate"]["feasible"] is True
    assert near["deadline_t"] == pytest.approx(near["requested_t"] + 60)
    far = (await svc.post({"kind": "goto", "target": {"x": 18, "y": 12}, "deadline_s": 3})).json()
    assert far["estimate"]["feasible"] is False
    assert far["slack_s"] < 0


async def test_deadline_at_is_read_on_the_robot_clock(svc: Service) -> None:
    now = (await svc.client.get("/api/v1/time")).json()
    assert now["now"].startswith("2030-01-01T08:00")
    r = await svc.post(
        {"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_at": "2030-01-01T08:02:00Z"}
    )
    assert r.status_code == 201, r.text
    task = r.json()
    assert task["deadline_at"] == "2030-01-01T08:02:00.000000Z"
    assert task["deadline_t"] == pytest.approx(120.0 - now["t"], abs=1e-6) or task[
        "deadline_t"
    ] == pytest.approx(120.0)


async def test_with_speed_iso_times_stay_wall_times(tmp_path: Path) -> None:
    async with open_service(tmp_path, speed=20.0) as svc:
        await svc.cycles(40)  # 2 robot seconds = 0.1 wall seconds
        t = (await svc.client.get("/api/v1/time")).json()
        assert t["t"] == pytest.approx(2.0) and t["now"] == "2030-01-01T08:00:00.100000Z"
        task = (await svc.post({**BODIES["goto"], "deadline_s": 120})).json()
        assert task["deadline_at"] == "2030-01-01T08:00:06.100000Z"  # 120 robot s = 6 wall s
        at = {"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_at": "2030-01-01T08:00:10.100Z"}
        assert (await svc.post(at)).json()["deadline_t"] == pytest.approx(2.0 + 200.0)


async def test_a_task_read_back_from_the_store_keeps_its_robot_times(tmp_path: Path) -> None:
    """A list page answers from the store for a task the loop's state does not hold (a
    served loop's state can lag its store by a delta): its times are the live record's, even
    at ``--speed 100``, where a millisecond ISO instant is a tenth of a robot second."""
    async with open_service(tmp_path, speed=100.0) as svc:
        await svc.cycles(3)
        task = (await svc.post({**BODIES["goto"], "deadline_s": 30})).json()
        for _ in range(400):
            if svc.task(task["id"]).finished:
                break
            await svc.cycles(1)
        live = svc.loop.state.public(svc.task(task["id"]))
        row = await svc.loop.store.get_task(task["id"])
        assert row is not None
        stored = TaskRecord.from_stored(row.data, row.events, svc.clock)
        back = svc.loop.state.public(stored)
        assert live["status"] == "completed"
        for key in ("requested_t", "deadline_t", "completed_t", "finished_t"):
            assert back[key] == live[key], key


async def test_a_new_task_bids_in_the_very_next_cycle(svc: Service) -> None:
    task = (await svc.post(BODIES["goto"])).json()
    await svc.cycles(1)
    auctions = (await svc.client.get("/api/v1/auctions/latest")).json()
    drive = auctions["drive"]
    assert drive["winner_task"] == task["id"]
    assert drive["winner_label"] == "hall"
    bid = next(b for b in drive["bids"] if b["task"] == task["id"])
    assert {
        "behavior",
        "label",
        "kind",
        "metrics",
        "contributions",
        "level",
        "deadline",
        "time_left",
    } <= set(bid)
    assert "time" in bid["contributions"]
    got = (await svc.client.get(f"/api/v1/tasks/{task['id']}")).json()
    assert got["status"] == "active"
    robot = (await svc.client.get("/api/v1/robot")).json()
    assert robot["resources"]["drive"]["task"] == task["id"]


async def test_a_goto_completes_and_its_event_log_counts_up(svc: Service) -> None:
    task = (await svc.post(BODIES["goto"])).json()
    await svc.run_until(lambda: svc.task(task["id"]).finished)
    got = (await svc.client.get(f"/api/v1/tasks/{task['id']}")).json()
    assert got["status"] == "completed"
    assert got["completed_at"] is not None and got["late"] is False
    events = (await svc.client.get(f"/api/v1/tasks/{task['id']}/events")).json()
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    kinds = [e["kind"] for e in events]
    assert kinds[0] == "accepted" and kinds[-1] == "completed"
    assert "active" in kinds and "won" in kinds
    later = (await svc.client.get(f"/api/v1/tasks/{task['id']}/events", params={"after": 2})).json()
    assert [e["seq"] for e in later] == list(range(3, len(events) + 1))


async def test_list_filters_by_status_and_pages(svc: Service) -> None:
    ids = []
    for i in range(5):
        body = {"kind": "goto", "target": {"x": 3 + i * 0.5, "y": 3}, "label": f"t{i}"}
        ids.append((await svc.post(body)).json()["id"])
    await svc.client.delete(f"/api/v1/tasks/{ids[1]}")
    r = await svc.client.get("/api/v1/tasks", params={"limit": 2, "offset": 1})
    assert [t["id"] for t in r.json()] == ids[1:3]
    assert r.headers["x-total-count"] == "5"
    cancelled = (await svc.client.get("/api/v1/tasks", params={"status": "cancelled"})).json()
    assert [t["id"] for t in cancelled] == [ids[1]]
    queued = await svc.client.get("/api/v1/tasks", params={"status": "queued,active"})
    assert [t["id"] for t in queued.json()] == [ids[0], *ids[2:]]
    bad = await svc.client.get("/api/v1/tasks", params={"status": "sleeping"})
    assert bad.status_code == 422 and "status" in bad.json()["detail"]
    assert (await svc.client.get("/api/v1/tasks", params={"limit": 0})).status_code == 422


async def test_cancel_ends_cancelled_and_leaves_the_auction_next_cycle(svc: Service) -> None:
    task = (await svc.post(BODIES["goto"])).json()
    await svc.cycles(2)
    r = await svc.client.delete(f"/api/v1/tasks/{task['id']}")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    await svc.cycles(1)
    auctions = (await svc.client.get("/api/v1/auctions/latest")).json()
    assert all(b["task"] != task["id"] for b in auctions["drive"]["bids"])
    assert auctions["drive"]["winner_task"] is None
    again = await svc.client.delete(f"/api/v1/tasks/{task['id']}")
    assert again.status_code == 409 and "cancelled" in again.json()["detail"]
    assert again.json()["field"] == "id"
    events = (await svc.client.get(f"/api/v1/tasks/{task['id']}/events")).json()
    assert [e["kind"] for e in events].count("cancelled") == 1


async def test_unknown_task_is_404_naming_the_id(svc: Service) -> None:
    for method, path in [("GET", ""), ("GET", "/events"), ("DELETE", "")]:
        r = await svc.client.request(method, f"/api/v1/tasks/nope{path}")
        assert r.status_code == 404
        assert "nope" in r.json()["detail"]


async def test_idempotency_key_returns_the_same_task(svc: Service) -> None:
    headers = {"Idempotency-Key": "order-42"}
    first = await svc.post(BODIES["goto"], headers=headers)
    second = await svc.post(BODIES["goto"], headers=headers)
    assert first.status_code == second.status_code == 201
    assert second.json()["id"] == first.json()["id"]
    assert second.headers.get("idempotent-replayed") == "true"
    assert len((await svc.client.get("/api/v1/tasks")).json()) == 1
    other = await svc.post(BODIES["drop"], headers=headers)
    assert other.status_code == 409 and "Idempotency-Key" in other.json()["detail"]


async def test_idempotency_key_survives_a_restart(tmp_path: Path) -> None:
    headers = {"Idempotency-Key": "k-1"}
    async with open_service(tmp_path) as a:
        first = (await a.post(BODIES["visit"], headers=headers)).json()
    async with open_service(tmp_path) as b:
        again = await b.post(BODIES["visit"], headers=headers)
        assert again.json()["id"] == first["id"]
        assert len((await b.client.get("/api/v1/tasks")).json()) == 1


async def test_concurrent_retries_with_one_key_make_one_task(svc: Service) -> None:
    import asyncio

    headers = {"Idempotency-Key": "burst"}
    answers = await asyncio.gather(*(svc.post(BODIES["find"], headers=headers) for _ in range(5)))
    assert {r.status_code for r in answers} == {201}
    assert len({r.json()["id"] for r in answers}) == 1
    assert len((await svc.client.get("/api/v1/tasks")).json()) == 1


async def test_a_goal_the_arbiter_cannot_take_fails_its_task_and_frees_the_key(
    svc: Service, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(goal: object) -> None:
        raise RuntimeError("arbiter bug")

    monkeypatch.setattr(svc.loop.arbiter, "add", broken)
    headers = {"Idempotency-Key": "k-broken"}
    first = await svc.post(BODIES["goto"], headers=headers)
    assert first.status_code == 201
    task = (await svc.client.get(f"/api/v1/tasks/{first.json()['id']}")).json()
    assert task["status"] == "failed" and "RuntimeError: arbiter bug" in task["error"]
    assert first.json()["status"] == "failed"  # the answer says so too, not "queued"
    again = await svc.post(BODIES["goto"], headers=headers)  # answered, not left waiting
    assert again.json()["id"] == first.json()["id"]
