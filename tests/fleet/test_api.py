"""The fleet service's HTTP API over in-memory agents and a real nats-server: the
single-robot task surface plus robots, pinning, per-robot and fleet-wide e-stop."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path

import httpx
import pytest

from app.fleet.agent import Agent
from app.fleet.api import create_fleet_app
from app.fleet.memrobot import MemoryRobot
from app.fleet.natsserver import NatsServer
from app.fleet.service import FleetService
from app.robot.world import default_world
from app.settings import Settings
from app.store import Store
from tests.fleet.conftest import until

ROBOT_FIELDS = {"id", "pose", "velocity", "mode", "driver", "tasks", "alive", "last_seen"}


@pytest.fixture
def fleet_settings() -> Settings:
    """The service's settings (a test may parametrize this name to change them)."""
    return Settings(db=":memory:")


@pytest.fixture
async def client(
    nats_server: NatsServer, tmp_path: Path, fleet_settings: Settings
) -> AsyncIterator[httpx.AsyncClient]:
    svc = FleetService(url=nats_server.url, store=Store(tmp_path / "fleet.db"), speed=10.0)
    await svc.start()
    runner = asyncio.create_task(svc.run())
    stop = asyncio.Event()
    robots = {rid: MemoryRobot(rid, pose, time_speed=10.0, run_hz=50)
              for rid, pose in (("a", (2.0, 2.0)), ("b", (18.0, 2.0)))}  # fmt: skip
    agents = [asyncio.create_task(Agent(r, url=nats_server.url, robot_id=rid).run(stop))
              for rid, r in robots.items()]  # fmt: skip
    app = create_fleet_app(fleet_settings, svc, default_world())
    app.state.robots = robots
    app.state.svc = svc
    transport = httpx.ASGITransport(app=app)
    try:
        await until(lambda: len(svc.robots.alive()) == 2, what="two robots")
        async with httpx.AsyncClient(transport=transport, base_url="http://fleet") as c:
            yield c
    finally:
        stop.set()
        await asyncio.gather(*agents, return_exceptions=True)
        runner.cancel()
        with contextlib.suppress(BaseException):
            await runner
        await svc.close()


async def test_robots_list_every_robot_with_the_contract_fields(client: httpx.AsyncClient) -> None:
    robots = (await client.get("/api/v1/robots")).json()
    assert sorted(r["id"] for r in robots) == ["a", "b"]
    for r in robots:
        assert set(r) >= ROBOT_FIELDS and r["alive"] is True and r["mode"] == "running"
    one = await client.get("/api/v1/robots/b")
    assert one.status_code == 200 and one.json()["pose"]["x"] == 18.0
    missing = await client.get("/api/v1/robots/zed")
    assert missing.status_code == 404 and missing.json()["field"] == "id"


async def test_a_task_is_auctioned_carries_its_robot_and_a_live_eta(
    client: httpx.AsyncClient,
) -> None:
    r = await client.post("/api/v1/tasks", json={"kind": "goto", "target": {"x": 17, "y": 3},
                                                 "deadline_s": 300})  # fmt: skip
    assert r.status_code == 201
    task = r.json()
    assert task["robot"] == "b" and task["status"] == "queued" and task["deadline_at"]

    async def has_eta() -> bool:
        got = (await client.get(f"/api/v1/tasks/{task['id']}")).json()
        return got["eta"] is not None or got["status"] == "completed"

    for _ in range(200):
        if await has_eta():
            break
        await asyncio.sleep(0.02)
    else:
        raise AssertionError("no eta and not completed")
    mine = (await client.get("/api/v1/tasks?robot=b")).json()
    assert [t["id"] for t in mine] == [task["id"]]
    kinds = [e["kind"] for e in (await client.get(f"/api/v1/tasks/{task['id']}/events")).json()]
    assert kinds[:2] == ["accepted", "assigned"]


async def test_bad_bodies_are_422_naming_the_field(client: httpx.AsyncClient) -> None:
    r = await client.post("/api/v1/tasks", json={"kind": "goto"})
    assert r.status_code == 422
    r = await client.post("/api/v1/tasks", json={"kind": "goto", "target": {"x": 1, "y": 1},
                                                 "robot": "zed"})  # fmt: skip
    assert r.status_code == 422 and r.json()["field"] == "robot"
    bad = [{"kind": "goto", "target": {"x": 1, "y": 1}}, {"kind": "goto", "target": {"x": 1}}]
    r = await client.post("/api/v1/tasks:batch", json=bad)
    assert r.status_code == 422 and r.json()["field"].startswith("[1].target")
    start_by = {"kind": "goto", "target": {"x": 1, "y": 1}, "deadline_s": 9, "reading": "start"}
    r = await client.post("/api/v1/tasks", json=start_by)  # one robot's only: said, not lost
    assert r.status_code == 422 and r.json()["field"] == "reading", r.text
    assert (await client.get("/api/v1/tasks")).json() == []


async def test_a_batch_is_all_or_nothing_with_the_single_robot_checks(
    client: httpx.AsyncClient,
) -> None:
    ok = {"kind": "goto", "target": {"x": 3, "y": 4}}
    cases = {
        "[3].target": {"kind": "goto", "target": {"x": 8, "y": 3}},  # inside a wall
        "[2].target": {"kind": "goto", "target": {"x": 500, "y": 3}},  # off the map
        "[1].object": {"kind": "pick", "object": "no-such-thing"},
        "[0].deadline_s": {"kind": "goto", "target": {"x": 3, "y": 4}, "deadline_s": -1},
    }
    for field, bad in cases.items():
        index = int(field[1])
        batch = [ok] * index + [bad] + [ok]
        r = await client.post("/api/v1/tasks:batch", json=batch)
        assert r.status_code == 422, (field, r.text)
        assert r.json()["field"] == field, r.text
    r = await client.post("/api/v1/tasks", json=cases["[3].target"])
    assert r.status_code == 422 and r.json()["field"] == "target"
    r = await client.post("/api/v1/tasks:batch", json=[ok] * 1001)
    assert r.status_code == 422 and r.json()["field"] == "body"
    r = await client.post("/api/v1/tasks:batch", json=[])
    assert r.status_code == 422
    listed = await client.get("/api/v1/tasks")
    assert listed.json() == [] and listed.headers["x-total-count"] == "0"


@pytest.mark.parametrize(
    "fleet_settings", [Settings(db=":memory:", rate_limit_per_s=0.001, rate_burst=3)]
)
async def test_mutating_routes_share_the_single_robots_rate_limit(
    client: httpx.AsyncClient,
) -> None:
    body = {"kind": "goto", "target": {"x": 3, "y": 4}}
    assert (await client.post("/api/v1/tasks", json=body)).status_code == 201
    assert (await client.post("/api/v1/tasks:batch", json=[body])).status_code == 201
    assert (await client.delete("/api/v1/tasks/nope")).status_code == 404
    for method, path in (("POST", "/api/v1/tasks"), ("POST", "/api/v1/robot/release"),
                         ("DELETE", "/api/v1/tasks/nope")):  # fmt: skip
        r = await client.request(method, path, json=body)
        assert r.status_code == 429, (path, r.text)
        assert r.json()["detail"].startswith("rate:") and int(r.headers["retry-after"]) >= 1
    for _ in range(2):  # as for one robot, an e-stop always gets through
        assert (await client.post("/api/v1/robots/a/estop")).status_code == 200
        assert (await client.post("/api/v1/robot/estop")).status_code == 200
    reads = [await client.get("/api/v1/tasks") for _ in range(5)]
    assert all(r.status_code == 200 for r in reads)  # reads are not limited
    assert len(reads[-1].json()) == 2
    metrics = (await client.get("/metrics")).text
    assert 'abbra_fleet_rejected_total{reason="rate_limit"} 3' in metrics


async def test_a_pinned_task_and_a_batch(client: httpx.AsyncClient) -> None:
    r = await client.post("/api/v1/tasks", json={"kind": "goto", "target": {"x": 3, "y": 3},
                                                 "robot": "b"})  # fmt: skip
    assert r.status_code == 201 and r.json()["robot"] == "b" and r.json()["pinned"] is True
    r = await client.post("/api/v1/tasks:batch", json=[
        {"kind": "goto", "target": {"x": 3, "y": 4}}, {"kind": "goto", "target": {"x": 17, "y": 4}}
    ])  # fmt: skip
    assert r.status_code == 201 and len(r.json()) == 2
    ids = [t["id"] for t in r.json()]
    for _ in range(300):
        got = [(await client.get(f"/api/v1/tasks/{i}")).json()["robot"] for i in ids]
        if all(got):
            break
        await asyncio.sleep(0.02)
    assert set(got) <= {"a", "b"}


async def test_estop_one_robot_then_all_then_release(client: httpx.AsyncClient) -> None:
    robots = client._transport.app.state.robots  # type: ignore[attr-defined]
    r = await client.post("/api/v1/robots/a/estop")
    assert r.status_code == 200 and r.json()["id"] == "a"
    await until(lambda: robots["a"].estopped and not robots["b"].estopped, what="a stopped")
    r = await client.post("/api/v1/robot/estop")
    assert r.status_code == 200 and sorted(r.json()["robots"]) == ["a", "b"]
    await until(lambda: all(x.estopped for x in robots.values()), what="all stopped")
    await client.post("/api/v1/robot/release")
    await until(lambda: not any(x.estopped for x in robots.values()), what="released")
    assert (await client.post("/api/v1/robots/zed/estop")).status_code == 404


async def test_finished_tasks_past_the_memory_bound_are_read_back_from_the_store(
    client: httpx.AsyncClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    from app.fleet import ledger

    monkeypatch.setattr(ledger, "RECENT", 2)
    ids = []
    for k in range(5):
        r = await client.post("/api/v1/tasks", json={"kind": "goto", "target": {"x": 2 + k, "y": 3},
                                                     "label": f"k{k}"})  # fmt: skip
        ids.append(r.json()["id"])
        await client.delete(f"/api/v1/tasks/{r.json()['id']}")
    app = client._transport.app  # type: ignore[attr-defined]
    svc = app.state.svc
    assert sum(1 for i in ids if i in svc.tasks) == 2  # the two latest
    listed = await client.get("/api/v1/tasks?status=cancelled")
    assert [t["id"] for t in listed.json()] == ids and listed.headers["x-total-count"] == "5"
    old = await client.get(f"/api/v1/tasks/{ids[0]}")
    assert old.status_code == 200 and old.json()["label"] == "k0"
    kinds = [e["kind"] for e in (await client.get(f"/api/v1/tasks/{ids[0]}/events")).json()]
    assert kinds[0] == "accepted" and kinds[-1] == "cancelled"
    again = await client.delete(f"/api/v1/tasks/{ids[0]}")
    assert again.status_code == 409


async def test_the_dashboards_fields_time_slack_finished_and_the_map_frame(
    client: httpx.AsyncClient,
) -> None:
    from app.fleet.api import snapshot

    svc = client._transport.app.state.svc  # type: ignore[attr-defined]
    body = {"kind": "goto", "target": {"x": 3, "y": 4}, "deadline_s": 300}
    task = (await client.post("/api/v1/tasks", json=body)).json()
    assert task["finished_t"] is None and task["completed_t"] is None
    assert 0 < task["slack_s"] <= 300  # robot seconds: deadline - now - estimate
    plain = await client.post("/api/v1/tasks", json={"kind": "goto", "target": body["target"]})
    assert plain.json()["slack_s"] is None
    done = (await client.delete(f"/api/v1/tasks/{task['id']}")).json()
    assert done["slack_s"] is None and done["finished_t"] >= task["requested_t"]
    snap = snapshot(svc, default_world())
    clock_t = (await client.get("/api/v1/time")).json()["t"]
    assert set(snap["time"]) >= {"t", "now", "speed"} and 0 <= clock_t - snap["time"]["t"] < 60
    assert {t["id"]: t["finished_t"] for t in snap["tasks"]}[task["id"]] == done["finished_t"]
    view = (await client.get("/api/v1/map")).json()
    assert view["origin"] == [0.0, 0.0] and view["resolution"] > 0 and view["grid"] is None
    assert view["walls"] and snap["map"] == view
    for o in view["objects"]:
        assert {"known", "portable", "held", "true_position"} <= set(o)
        assert o["known"] is (o["position"] is not None) and o["held"] is False
    assert (await client.get("/api/v1/map?walls=false")).json()["walls"] == []
    image = await client.get("/api/v1/map/image.png")
    assert image.status_code == 404 and image.json()["field"] == "map"


async def test_on_a_map_file_the_fleet_serves_its_frame_and_picture_and_checks_its_cells(
    tmp_path: Path,
) -> None:
    from app.fleet.cli import fleet_world
    from app.robot.mapfile import map_world

    world = map_world("apartment")[0]
    assert fleet_world(argparse.Namespace(map="apartment", scenario=None)).size_m == world.size_m
    svc = FleetService(url="nats://127.0.0.1:1", store=Store(tmp_path / "fleet.db"))
    app = create_fleet_app(Settings(db=":memory:"), svc, world)  # no lifespan: nothing is sent
    async with httpx.AsyncClient(
        transport=httpx.ASGITransport(app=app), base_url="http://fleet"
    ) as c:
        view = (await c.get("/api/v1/map")).json()
        assert view["origin"] == list(world.origin_m) and view["grid"]["image"].endswith(".png")
        assert (view["grid"]["width"], view["grid"]["height"]) == world.occupancy.shape[::-1]  # type: ignore[union-attr]
        image = await c.get("/api/v1/map/image.png?max_px=64")
        assert image.status_code == 200 and image.content.startswith(b"\x89PNG")
        sofa = {"kind": "goto", "target": {"x": 3.5, "y": 3.0}}  # an occupied cell
        r = await c.post("/api/v1/tasks:batch", json=[{"kind": "goto", "target": {"x": -3.0,
                                                       "y": -3.5}}, sofa])  # fmt: skip
        assert r.status_code == 422 and r.json()["field"] == "[1].target"
        assert "occupied cell" in r.json()["detail"]


async def test_idempotency_keys_work_as_for_one_robot_single_and_batch(
    client: httpx.AsyncClient,
) -> None:
    body = {"kind": "goto", "target": {"x": 3, "y": 4}}
    first = await client.post("/api/v1/tasks", json=body, headers={"Idempotency-Key": "k1"})
    again = await client.post("/api/v1/tasks", json=body, headers={"Idempotency-Key": "k1"})
    assert first.status_code == again.status_code == 201
    assert again.json()["id"] == first.json()["id"] and again.headers["idempotent-replayed"]
    other = await client.post("/api/v1/tasks", json={**body, "label": "x"},
                              headers={"Idempotency-Key": "k1"})  # fmt: skip
    assert other.status_code == 409 and other.json()["field"] == "Idempotency-Key"
    batch = [body, {"kind": "goto", "target": {"x": 17, "y": 4}}]
    one = await client.post("/api/v1/tasks:batch", json=batch, headers={"Idempotency-Key": "b"})
    two = await client.post("/api/v1/tasks:batch", json=batch, headers={"Idempotency-Key": "b"})
    assert one.status_code == two.status_code == 201 and "idempotent-replayed" in two.headers
    assert [t["id"] for t in two.json()] == [t["id"] for t in one.json()]
    listed = await client.get("/api/v1/tasks")
    assert listed.headers["x-total-count"] == "3"


async def test_a_retry_is_answered_before_its_body_is_judged_again(
    client: httpx.AsyncClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    from app.runtime.errors import Rejected

    body, key = {"kind": "goto", "target": {"x": 3, "y": 4}}, {"Idempotency-Key": "r"}
    first = await client.post("/api/v1/tasks", json=body, headers=key)
    tasks = client._transport.app.state.tasks  # type: ignore[attr-defined]

    def refuse(*args: object) -> None:
        raise Rejected("target: refused now (e.g. a deadline_at that has passed)", "target")

    monkeypatch.setattr(tasks, "order_of", refuse)
    again = await client.post("/api/v1/tasks", json=body, headers=key)
    assert again.status_code == 201 and again.json()["id"] == first.json()["id"]
    fresh = await client.post("/api/v1/tasks", json=body)
    assert fresh.status_code == 422 and fresh.json()["field"] == "target"
