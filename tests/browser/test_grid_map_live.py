"""The dashboard on a ROS map world: ``abbra serve --map apartment`` (the bundled example).

The map is drawn as its picture, in its own frame (the YAML origin kept, so coordinates are
negative on the left and bottom); a target clicked on the map is the point in that frame and
is sent as such. On the default world, a find of an object nobody has seen yet says "no
estimate yet" (its estimate is null, never a made-up 0).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.browser.harness import (
    DESKTOP,
    Server,
    Watched,
    choose,
    click_world,
    open_page,
    start_server,
    task_row,
    wait_live,
)

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def apartment(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = start_server(tmp_path_factory.mktemp("apartment"), extra=("--map", "apartment"))
    yield s
    s.stop()


@pytest.fixture
def page_on_map(browser: Browser, apartment: Server) -> Iterator[Watched]:
    w = open_page(browser, apartment.url, DESKTOP)
    yield w
    w.context.close()


def test_a_ros_map_is_one_picture_in_its_own_frame_and_clicks_land_there(
    page_on_map: Watched, apartment: Server, artifacts: Path
) -> None:
    page = page_on_map.page
    wait_live(page)
    page.wait_for_function("() => window.abbra.mapView.floor.ready")
    grid = page.evaluate("() => window.abbra.store.map.grid")
    origin = page.evaluate("() => window.abbra.store.map.origin")
    assert grid["width"] > 0 and origin[0] < 0 and origin[1] < 0  # the apartment's own frame
    with apartment.client() as http:
        free = http.get("api/v1/map").json()
    target = (2.5, -2.5)  # the kitchen, in the map frame (see the maps notes)
    assert free["origin"] == origin

    choose(page, "kind-group", "goto")
    click_world(page, *target)
    expect(page.locator("#target-x")).to_have_value("2.5")
    expect(page.locator("#target-y")).to_have_value("-2.5")
    page.fill("#task-label", "kitchen")
    choose(page, "task-filter", "all")
    page.click("#submit-task")
    row = task_row(page, "kitchen")
    expect(row).to_have_count(1)
    task_id = row.get_attribute("data-task-id")
    with apartment.client() as http:
        assert http.get(f"api/v1/tasks/{task_id}").json()["target"] == {"x": 2.5, "y": -2.5}
    page.locator(".map-card").screenshot(path=str(artifacts / "dashboard-ros-map.png"))
    assert page.evaluate("() => window.abbra.contractErrors") == []
    page_on_map.assert_no_errors()


def test_a_find_of_an_unseen_object_says_no_estimate_yet(desktop: Watched, server: Server) -> None:
    page = desktop.page
    wait_live(page)
    with server.client() as http:
        r = http.post("api/v1/tasks", json={"kind": "find", "object": "green-cup", "label": "cup"})
        r.raise_for_status()
        assert r.json()["estimate"] == {"time_left_s": None, "feasible": None}
        task_id = r.json()["id"]
    choose(page, "task-filter", "all")
    row = page.locator(f"li.task[data-task-id='{task_id}']")
    expect(row.locator(".no-estimate")).to_have_text("no estimate yet")
    with server.client() as http:
        http.delete(f"api/v1/tasks/{task_id}").raise_for_status()
    desktop.assert_no_errors()
