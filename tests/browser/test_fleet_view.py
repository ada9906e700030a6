"""The dashboard of a fleet, against a scripted fleet service in the shapes of app/fleet/api.py.

The page's HTTP and WebSocket traffic is answered by the test (Playwright routes), so these
tests pin the dashboard's side of the fleet contract: every robot on the map in its colour,
the lost one shown lost, each task's assignee, each robot's planned tasks in order, and the
per-robot and fleet-wide stops going to their endpoints.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Route, WebSocketRoute, expect

from tests.browser.harness import DESKTOP, Server, Watched, open_page

pytestmark = pytest.mark.browser

NOW_T = 100.0


def robot(
    rid: str, colour: int, x: float, y: float, plan: list[tuple[str, float]], **kw: Any
) -> Any:
    alive = kw.pop("alive", True)
    out = {
        "id": rid, "robot_id": rid, "alive": alive, "last_seen": "2026-12-18T05:28:28.946Z",
        "colour": colour, "pose": {"x": x, "y": y, "heading": 0.5},
        "velocity": {"linear": 0.4, "angular": 0.0}, "mode": "running" if alive else "lost",
        "estop": False, "fault": None, "driver": {"name": "sim", "radius_m": 0.3},
        "resources": ["camera", "drive", "gripper"], "speed": 5.0,
        "tasks": [t for t, _ in plan], "path": [[x, y], [x + 2, y + 1]] if plan else None,
        "plan": [{"task": t, "attempt": 1, "status": "active" if i == 0 else "queued", "eta": eta,
                  "eta_at": "2026-12-18T05:29:02.100Z", "feasible": True}
                 for i, (t, eta) in enumerate(plan)],
        "link_buffered": 0,
    }  # fmt: skip
    out.update(kw)
    return out


def task(tid: str, label: str, rid: str | None, eta: float | None, x: float, y: float) -> Any:
    return {
        "id": tid, "kind": "goto", "label": label, "status": "active" if rid else "queued",
        "robot": rid, "attempt": 1, "pinned": False, "requested_at": "2026-12-18T05:28:00.000Z",
        "deadline_at": None, "constraint": None, "late_policy": "drop", "bidding": "paper",
        "eta": eta, "eta_at": None, "late": False,
        "estimate": {"time_left_s": None if eta is None else eta - NOW_T, "feasible": None},
        "completed_at": None, "finished_at": None,
        "target": {"x": x, "y": y}, "object": None, "requester": None, "error": None,
        "requested_t": 90.0, "deadline_t": None,
    }  # fmt: skip


ROBOTS = [
    robot("robot-1", 0, 3.0, 3.0, [("t1", 120.0), ("t2", 150.0)]),
    robot("robot-2", 1, 15.0, 10.0, [("t3", 130.0)]),
    robot("robot-3", 2, 8.0, 12.0, [], alive=False),
]
TASKS = [
    task("t1", "kitchen", "robot-1", 120.0, 6.0, 4.0),
    task("t2", "hall", "robot-1", 150.0, 11.0, 3.0),
    task("t3", "lab", "robot-2", 130.0, 17.0, 13.0),
]
MAP = {"size": [20.0, 15.0], "walls": [[5.0, 0.0, 5.0, 8.0]],
       "objects": [{"name": "green-cup", "color": "green", "position": None}]}  # fmt: skip
TIME = {
    "t": NOW_T,
    "now": "2026-12-18T05:28:30.000Z",
    "wall": "2026-12-18T05:28:30.000Z",
    "speed": 5.0,
}


class Fleet:
    """The scripted service: what it answers, and the requests it saw."""

    def __init__(self) -> None:
        self.posts: list[str] = []
        self.robots = {r["id"]: r for r in ROBOTS}
        self.socket: WebSocketRoute | None = None

    def http(self, route: Route) -> None:
        path = route.request.url.split("/api/v1/", 1)[1].split("?")[0]
        if route.request.method == "POST":
            self.posts.append(path)
            if path.startswith("robots/"):
                rid, verb = path.split("/")[1:3]
                mode = "estopped" if verb == "estop" else "running"
                self.robots[rid] = {**self.robots[rid], "mode": mode, "estop": verb == "estop"}
                return route.fulfill(json=self.robots[rid])
            stop = path.endswith("estop")
            ids = [r for r, v in self.robots.items() if v["alive"]]
            body = {"mode": "estopped" if stop else "running", "estop": stop, "robots": ids}
            return route.fulfill(json=body)
        robots = list(self.robots.values())
        answers = {"robot": {"mode": "running", "estop": False, "robots": robots},
                   "robots": robots, "tasks": TASKS, "map": MAP, "time": TIME}  # fmt: skip
        return route.fulfill(json=answers[path])

    def stream(self, ws: WebSocketRoute) -> None:
        self.socket = ws
        snapshot = {"type": "snapshot", "fleet": True, "robots": ROBOTS, "tasks": TASKS,
                    "map": MAP, "time": TIME}  # fmt: skip
        ws.send(json.dumps(snapshot))

    def send_robot(self, body: Any) -> None:
        assert self.socket is not None
        self.socket.send(json.dumps({"type": "robot", **body}))


@pytest.fixture
def fleet_page(
    browser: Browser, server: Server, request: pytest.FixtureRequest
) -> Iterator[tuple[Watched, Fleet]]:
    fleet = Fleet()
    w = open_page(browser, "about:blank", DESKTOP)
    w.page.route("**/api/v1/**", fleet.http)
    w.page.route_web_socket("**/api/v1/stream*", fleet.stream)
    w.page.goto(server.url)  # the page's own files come from a real server
    yield w, fleet
    w.context.close()


def test_a_fleet_shows_every_robot_its_plan_its_tasks_and_the_lost_one(
    fleet_page: tuple[Watched, Fleet], artifacts: Path
) -> None:
    w, _ = fleet_page
    page = w.page
    expect(page.locator("#robots-card")).to_be_visible()
    expect(page.locator("li.robot")).to_have_count(3)
    expect(page.locator("#mode-text")).to_have_text("Running · 3 robots · 1 lost")
    one = page.locator("li.robot[data-robot-id='robot-1']")
    expect(one.locator(".slot")).to_have_count(2)
    assert one.locator(".slot").all_inner_texts() == ["kitchen", "hall"]  # in planned order
    lost = page.locator("li.robot[data-robot-id='robot-3']")
    expect(lost.locator(".robot-mode")).to_have_text("lost")
    expect(lost.locator("button")).to_have_count(0)  # nothing to send to a lost robot
    expect(page.locator("li.task", has_text="lab").locator(".chip-robot")).to_have_text("robot-2")
    # Each robot in its own colour on the map, and the robots' colours differ.
    colours = page.evaluate(
        "() => ['robot-1','robot-2','robot-3'].map(id => window.abbra.store.robotColor(id))"
    )
    assert len(set(colours)) == 3
    assert page.evaluate("() => window.abbra.store.robots.get('robot-3').alive") is False
    page.screenshot(path=str(artifacts / "dashboard-fleet.png"), full_page=True)
    assert page.evaluate("() => window.abbra.contractErrors") == []
    w.assert_no_errors()


def test_a_robot_stops_alone_and_the_top_button_stops_the_fleet(
    fleet_page: tuple[Watched, Fleet],
) -> None:
    w, fleet = fleet_page
    page = w.page
    two = page.locator("li.robot[data-robot-id='robot-2']")
    two.locator("button", has_text="Stop").click()
    expect(two.locator(".robot-mode")).to_have_text("e-stopped")
    expect(two.locator("button")).to_have_text("Release")
    assert fleet.posts == ["robots/robot-2/estop"]
    expect(page.locator("#mode-text")).to_contain_text("Running")  # the others still run

    fleet.send_robot({**fleet.robots["robot-1"], "pose": {"x": 4.0, "y": 3.5, "heading": 0.6}})
    page.wait_for_function("() => window.abbra.store.robots.get('robot-1').trail.length >= 2")

    page.click("#estop")
    expect(page.locator("#mode-text")).to_contain_text("E-stopped")
    expect(page.locator("#banner-text")).to_contain_text("every robot is halted")
    assert fleet.posts[-1] == "robot/estop"
    page.click("#estop")  # now "Release"
    expect(page.locator("#mode-text")).to_contain_text("Running")
    assert fleet.posts[-1] == "robot/release"
    w.assert_no_errors()
