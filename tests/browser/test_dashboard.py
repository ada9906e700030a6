"""The dashboard in headless Chromium against a live server: add, watch, cancel, stop.

Each test drives the real page the way a person would (clicks on the map, the form, the
emergency stop) and checks the result both on the page and through the HTTP API.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.browser.harness import (
    DESKTOP,
    Server,
    Watched,
    choose,
    click_world,
    far_points,
    open_page,
    submit_goto,
    task_row,
    wait_live,
)
from tests.browser.prefix_proxy import PrefixProxy

pytestmark = pytest.mark.browser


def test_a_task_placed_on_the_map_runs_to_completion_and_joins_the_winners_chart(
    desktop: Watched, server: Server
) -> None:
    page = desktop.page
    wait_live(page)
    click_world(page, 3.0, 4.0)
    expect(page.locator("#target-x")).to_have_value("3.0")
    expect(page.locator("#target-y")).to_have_value("4.0")
    page.fill("#task-label", "kitchen")
    page.fill("#deadline", "120")
    choose(page, "task-filter", "all")  # a short trip may finish before we look
    choose(page, "window-group", "0")  # the whole history, however slow the machine
    expect(page.locator("#feasibility")).to_have_attribute("data-state", "ok")
    expect(page.locator("#feasibility")).to_contain_text("Looks feasible")

    page.click("#submit-task")
    row = task_row(page, "kitchen")
    expect(row).to_have_count(1)
    task_id = row.get_attribute("data-task-id")
    expect(page.locator("#feasibility")).to_contain_text("is feasible")

    page.wait_for_function(
        "id => window.abbra.store.tasks.get(id)?.status === 'completed'", arg=task_id
    )
    expect(task_row(page, "kitchen").locator(".status")).to_have_text("completed")
    page.wait_for_function("() => (window.abbra.chart.drawn?.drive || []).includes('kitchen')")
    page.locator("#winners").scroll_into_view_if_needed()
    page.evaluate(  # point at the kitchen bar where it is drawn right now
        """id => { const c = document.getElementById("winners"), r = c.getBoundingClientRect();
                   const h = window.abbra.chart.hits.find(h => h.seg.task === id);
                   const x = r.left + (h.x0 + h.x1) / 2, y = r.top + (h.y0 + h.y1) / 2;
                   c.dispatchEvent(new MouseEvent("mousemove", { clientX: x, clientY: y })); }""",
        task_id,
    )
    expect(page.locator(".chart-tip")).to_contain_text("kitchen · drive")
    with server.client() as http:
        assert http.get(f"api/v1/tasks/{task_id}").json()["status"] == "completed"
    desktop.assert_no_errors()


def test_a_deadline_that_cannot_be_met_is_flagged_before_and_after_submit(
    desktop: Watched, server: Server
) -> None:
    page = desktop.page
    wait_live(page)
    with server.client() as http:
        http.post("api/v1/robot/estop").raise_for_status()
        try:
            choose(page, "kind-group", "goto")
            (x, y) = far_points(page, 1)[0]
            click_world(page, x, y)
            page.fill("#deadline", "1")
            feasibility = page.locator("#feasibility")
            expect(feasibility).to_have_attribute("data-state", "infeasible")
            expect(feasibility).to_contain_text("Deadline looks infeasible")
            page.fill("#deadline", "")
            expect(feasibility).to_have_attribute("data-state", "none")
            page.fill("#deadline", "1")
            page.fill("#task-label", "too-far")
            page.click("#submit-task")
            expect(feasibility).to_contain_text("not feasible")
            expect(feasibility).to_have_attribute("data-state", "infeasible")
        finally:
            http.post("api/v1/robot/release").raise_for_status()
    desktop.assert_no_errors()


def test_a_task_is_cancelled_from_the_list(desktop: Watched, server: Server) -> None:
    page = desktop.page
    wait_live(page)
    with server.client() as http:
        http.post("api/v1/robot/estop").raise_for_status()
        try:
            choose(page, "kind-group", "visit")
            page.select_option("#object-select", "blue-box")
            page.fill("#task-label", "look-at-box")
            page.click("#submit-task")
            row = task_row(page, "look-at-box")
            expect(row).to_have_count(1)
            task_id = row.get_attribute("data-task-id")
            row.locator("button.cancel").click()
            expect(task_row(page, "look-at-box")).to_have_count(0)
            choose(page, "task-filter", "done")
            expect(task_row(page, "look-at-box").locator(".status")).to_have_text("cancelled")
            assert http.get(f"api/v1/tasks/{task_id}").json()["status"] == "cancelled"
        finally:
            http.post("api/v1/robot/release").raise_for_status()
    desktop.assert_no_errors()


def test_the_emergency_stop_halts_a_moving_robot_and_release_lets_it_go(
    desktop: Watched, server: Server, artifacts: Path
) -> None:
    page = desktop.page
    wait_live(page)
    page.wait_for_function("() => window.abbra.store.robot?.pose != null")
    with server.client() as http:
        # Held still while the tasks go in, so that they are all still competing when we look.
        http.post("api/v1/robot/estop").raise_for_status()
        (x0, y0), (x1, y1) = far_points(page, 2)
        submit_goto(page, x0, y0, "far-corner", "200")
        submit_goto(page, x1, y1, "hall", "90")
        choose(page, "kind-group", "visit")
        page.select_option("#object-select", "green-cup")
        page.fill("#task-label", "cup")
        page.fill("#deadline", "")
        page.click("#submit-task")
        expect(task_row(page, "cup")).to_have_count(1)
        choose(page, "task-filter", "open")
        http.post("api/v1/robot/release").raise_for_status()
    expect(page.locator("#mode-pill")).to_have_attribute("data-mode", "running")
    page.wait_for_function("() => Math.abs(window.abbra.store.robot?.velocity?.linear ?? 0) > 0.05")
    page.wait_for_function("() => (window.abbra.store.auctions.drive?.bids || []).length >= 2")
    expect(page.locator(".bid").nth(1)).to_be_visible()
    page.screenshot(path=str(artifacts / "dashboard-desktop.png"), full_page=True)

    page.click("#estop")
    expect(page.locator("#mode-pill")).to_have_attribute("data-mode", "estopped")
    expect(page.locator("#banner")).to_be_visible()
    expect(page.locator("#banner")).to_contain_text("Emergency stop engaged")
    expect(page.locator("#estop-text")).to_have_text("Release")
    with server.client() as http:
        robot = http.get("api/v1/robot").json()
        assert robot["mode"] == "estopped"
        page.wait_for_function(
            "() => Math.abs(window.abbra.store.robot?.velocity?.linear ?? 1) < 1e-3"
        )
        robot = http.get("api/v1/robot").json()
        assert abs(robot["velocity"]["linear"]) < 1e-3
        page.screenshot(path=str(artifacts / "dashboard-estopped.png"))

        page.click("#estop")
        expect(page.locator("#mode-pill")).to_have_attribute("data-mode", "running")
        expect(page.locator("#banner")).to_be_hidden()
        assert http.get("api/v1/robot").json()["mode"] == "running"
    desktop.assert_no_errors()


def test_the_phone_layout_keeps_the_emergency_stop_in_reach(
    phone: Watched, server: Server, artifacts: Path
) -> None:
    page = phone.page
    wait_live(page)
    page.wait_for_function("() => window.abbra.store.map != null")
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= 390, f"the page scrolls sideways on a phone ({width} px wide)"
    estop = page.locator("#estop")
    expect(estop).to_be_in_viewport()
    page.screenshot(path=str(artifacts / "dashboard-phone.png"), full_page=True)
    page.mouse.wheel(0, 3000)
    page.wait_for_function("() => window.scrollY > 500")
    expect(estop).to_be_in_viewport()
    page.screenshot(path=str(artifacts / "dashboard-phone-scrolled.png"))
    phone.assert_no_errors()


@pytest.mark.parametrize(
    ("deadline_s", "state"),
    [(None, "none"), (100.0, "ok"), (6.0, "tight"), (4.0, "infeasible")],
)
def test_the_form_judges_a_deadline_against_the_straight_line_bound(
    desktop: Watched, deadline_s: float | None, state: str
) -> None:
    """5 m at 1 m/s needs at least 5 s: 4 s cannot work, 6 s is tight, 100 s is fine."""
    verdict = desktop.page.evaluate(
        """async (deadline) => {
            const { judgeDeadline } = await import("./js/feasibility.js");
            return judgeDeadline({ pose: { x: 1, y: 1 }, point: { x: 4, y: 5 }, speedMps: 1,
                                   deadlineS: deadline ?? NaN });
        }""",
        deadline_s,
    )
    assert verdict["state"] == state
    assert verdict["needed_s"] == pytest.approx(5.0)
    desktop.assert_no_errors()


def test_the_page_works_behind_a_path_prefix(browser: Browser, server: Server) -> None:
    """Every URL the page uses is relative, so a proxy may mount it under /robot/."""
    with PrefixProxy(server.url) as proxy:
        w = open_page(browser, proxy.url, DESKTOP)
        try:
            page = w.page
            wait_live(page)
            page.wait_for_function("() => window.abbra.store.map?.walls?.length > 0")
            with server.client() as http:
                http.post("api/v1/robot/estop").raise_for_status()
                try:
                    task_id = submit_goto(page, *far_points(page, 1)[0], "via-prefix")
                    assert http.get(f"api/v1/tasks/{task_id}").json()["label"] == "via-prefix"
                finally:
                    http.post("api/v1/robot/release").raise_for_status()
            w.assert_no_errors()
        finally:
            w.context.close()
