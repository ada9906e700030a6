"""The dashboard against a real one-machine fleet: ``abbra serve --robots 3``.

A private nats-server, three simulated agents and the fleet service, started by the test and
stopped by it. Every message and body goes through the page's contract (no errors allowed);
a task posted over HTTP shows its assignee, and the assignee's lane plans it.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.browser.harness import DESKTOP, Server, Watched, open_page, start_server, wait_live

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    # Speed 2 (the last --speed wins): trips last long enough to see them planned.
    s = start_server(tmp_path_factory.mktemp("fleet"), extra=("--robots", "3", "--speed", "2"))
    yield s
    s.stop()


@pytest.fixture
def fleet_desktop(browser: Browser, fleet: Server) -> Iterator[Watched]:
    w = open_page(browser, fleet.url, DESKTOP)
    yield w
    w.context.close()


def test_a_real_fleet_shows_its_three_robots_and_who_does_each_task(
    fleet_desktop: Watched, fleet: Server, artifacts: Path
) -> None:
    page = fleet_desktop.page
    wait_live(page)
    expect(page.locator("li.robot")).to_have_count(3, timeout=60_000)  # agents join
    with fleet.client() as http:
        ids = []
        for x, y in ((10.0, 13.0), (17.0, 9.5), (11.0, 3.0), (3.0, 6.5)):
            r = http.post("api/v1/tasks", json={"kind": "goto", "target": {"x": x, "y": y}})
            r.raise_for_status()
            ids.append(r.json()["id"])
    page.wait_for_function(
        "ids => ids.some(id => document.querySelector(`#robot-list .slot[data-task-id='${id}']`))",
        arg=ids,
    )
    task_id = page.evaluate(
        "ids => ids.find(id => document.querySelector(`#robot-list .slot[data-task-id='${id}']`))",
        ids,
    )
    row = page.locator(f"li.task[data-task-id='{task_id}']")
    expect(row.locator(".chip-robot")).to_have_count(1, timeout=30_000)
    robot_id = row.locator(".chip-robot").get_attribute("data-robot")
    lane = page.locator(f"li.robot[data-robot-id='{robot_id}'] .slot[data-task-id='{task_id}']")
    expect(lane).to_have_count(1, timeout=30_000)
    assert page.evaluate("() => window.abbra.store.now()") is not None  # the fleet's clock
    page.screenshot(path=str(artifacts / "dashboard-fleet-live.png"), full_page=True)
    assert page.evaluate("() => window.abbra.contractErrors") == []
    fleet_desktop.assert_no_errors()
