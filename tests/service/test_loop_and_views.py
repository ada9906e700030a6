"""Pacing without drift, the hub's bounded queues, stream messages, and the read-only views."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.runtime.hub import Hub
from app.runtime.pacer import Pacer
from tests.service.conftest import Service, open_service


def test_pacer_deadlines_do_not_drift_with_uneven_work() -> None:
    pacer = Pacer(0.05)
    pacer.start(100.0)
    now = 100.0
    for i in range(1, 1001):
        work = 0.001 + 0.03 * (i % 3) / 2  # 1 ms .. 31 ms of work, never a whole period
        now += work
        now += pacer.after_tick(now)  # sleep exactly what it asks
        assert now == pytest.approx(100.0 + 0.05 * i)
    assert pacer.overruns == 0


def test_pacer_counts_overruns_and_resynchronises_instead_of_bursting() -> None:
    pacer = Pacer(0.05)
    pacer.start(0.0)
    assert pacer.after_tick(0.06) == 0.0  # a 60 ms tick: late, catch up at once
    assert pacer.overruns == 1
    assert pacer.after_tick(0.07) == pytest.approx(0.03)  # back on the 50 ms grid
    assert pacer.after_tick(1.0) == 0.0  # a long stall
    assert pacer.after_tick(1.0) == pytest.approx(0.05)  # new grid from the stall, no burst
    assert pacer.lateness(1.06) == pytest.approx(0.01)


async def test_hub_drops_the_oldest_for_a_slow_subscriber_only() -> None:
    drops: list[int] = []
    hub = Hub(maxsize=4, on_drop=drops.append)
    slow = hub.subscribe(first={"type": "snapshot"})
    fast = hub.subscribe()
    got_fast = []
    for i in range(10):
        hub.publish({"type": "n", "i": i})
        got_fast.append(json.loads(await fast.get())["i"])
    assert got_fast == list(range(10))
    kept = [json.loads(slow.get_nowait()) for _ in range(slow.qsize())]
    assert [m["i"] for m in kept] == [6, 7, 8, 9]  # the snapshot and 0-5 were dropped
    assert sum(drops) == 7


async def test_stream_messages_have_the_contract_shapes(svc: Service) -> None:
    sub = svc.shell.hub.subscribe(first=svc.shell.snapshot())  # as the stream route does
    task = (await svc.post({"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_s": 60})).json()
    await svc.cycles(25)
    messages = [json.loads(sub.get_nowait()) for _ in range(sub.qsize())]
    assert messages[0]["type"] == "snapshot"
    snap = messages[0]
    assert {"t", "time", "robot", "map", "tasks", "auctions"} <= set(snap)
    by_type: dict[str, list[dict[str, object]]] = {}
    for m in messages:
        by_type.setdefault(str(m["type"]), []).append(m)
    assert {"auction", "robot", "task", "metrics"} <= set(by_type)
    kinds = [m["event"]["kind"] for m in by_type["task"]]  # type: ignore[index]
    assert "active" in kinds and "lost" not in kinds  # holding changes: log only, but the
    assert kinds.count("won") == 1  # first win, which sets started_t
    won = next(m for m in by_type["task"] if m["event"]["kind"] == "won")  # type: ignore[index]
    assert won["task"]["started_t"] == won["event"]["t"]  # type: ignore[index]
    log = (await svc.client.get(f"/api/v1/tasks/{task['id']}/events")).json()
    assert "won" in [e["kind"] for e in log]
    first_task = by_type["task"][0]
    assert first_task["event"]["kind"] == "accepted"  # type: ignore[index]
    assert first_task["task"]["id"] == task["id"]  # type: ignore[index]
    auction = by_type["auction"][-1]["auctions"]["drive"]  # type: ignore[index]
    assert {"resource", "t", "winner", "winner_task", "winner_label", "bids"} <= set(auction)
    robot = by_type["robot"][-1]
    for key in ("pose", "velocity", "mode", "resources", "driver", "trail", "path", "camera"):
        assert key in robot
    metrics = by_type["metrics"][-1]
    for key in ("cycle_ms_p50", "cycle_ms_p99", "jitter_ms_p99", "overruns", "cycles"):
        assert key in metrics


async def test_map_hides_positions_the_robot_does_not_know(svc: Service) -> None:
    m = (await svc.client.get("/api/v1/map")).json()
    assert m["size"] == [20.0, 15.0] and len(m["walls"]) == 5
    objects = {o["name"]: o for o in m["objects"]}
    assert objects["blue-box"]["position"] == [11.0, 12.0]  # known in the default world
    assert objects["green-cup"]["position"] is None
    assert objects["red-ball"]["position"] is None


async def test_time_health_metrics_docs_and_home(svc: Service) -> None:
    await svc.cycles(3)
    t = (await svc.client.get("/api/v1/time")).json()
    assert t["t"] == pytest.approx(0.15) and t["speed"] == 1.0 and t["now"].endswith("Z")
    health = await svc.client.get("/healthz")
    assert health.status_code == 200 and health.json()["status"] == "ok"
    text = (await svc.client.get("/metrics")).text
    for name in ("abbra_cycles_total", "abbra_cycle_seconds", "abbra_loop_overruns_total",
                 "abbra_tasks_active", "abbra_stream_clients"):  # fmt: skip
        assert name in text
    assert (await svc.client.get("/openapi.json")).json()["paths"]["/api/v1/tasks"]
    assert (await svc.client.get("/docs")).status_code == 200
    home = await svc.client.get("/")
    assert home.status_code == 200 and "ABBRA" in home.text
    missing = await svc.client.get("/api/v1/robots")
    assert missing.status_code == 404 and "/api/v1/robots" in missing.json()["detail"]
    slash = await svc.client.get("/api/v1/tasks/?status=queued")
    assert slash.status_code == 307
    assert slash.headers["location"].endswith("/api/v1/tasks?status=queued")


async def test_dashboard_folder_is_served_at_the_root(tmp_path: Path) -> None:
    web = tmp_path / "web"
    web.mkdir()
    (web / "index.html").write_text("<html><script src='app.js'></script>dash</html>")
    (web / "app.js").write_text("console.log(1)")
    async with open_service(tmp_path, web_dir=str(web)) as svc:
        assert "dash" in (await svc.client.get("/")).text
        assert (await svc.client.get("/app.js")).text == "console.log(1)"
        assert (await svc.client.get("/static/app.js")).status_code == 200
        assert (await svc.client.get("/api/v1/robot")).status_code == 200


async def test_each_app_has_its_own_metrics_registry(tmp_path: Path) -> None:
    async with open_service(tmp_path / "a") as a, open_service(tmp_path / "b") as b:
        await a.cycles(3)
        assert "abbra_cycles_total 3.0" in (await a.client.get("/metrics")).text
        assert "abbra_cycles_total 0.0" in (await b.client.get("/metrics")).text


async def test_clients_connecting_in_one_state_share_its_snapshot_text(svc: Service) -> None:
    await svc.post({"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_s": 60})
    first, again = svc.shell.snapshot(), svc.shell.snapshot()
    assert first is again  # one build and one encoding for a burst of connections
    assert json.loads(first)["type"] == "snapshot"
    task = (await svc.post({"kind": "goto", "target": {"x": 6, "y": 3}})).json()
    after = svc.shell.snapshot()  # the submission published a new state: a fresh snapshot
    assert after is not first
    assert task["id"] in {t["id"] for t in json.loads(after)["tasks"]}
    await svc.cycles(1)
    assert svc.shell.snapshot() is not after
