"""The winners chart starts from history (GET api/v1/auctions?since=T) and scrubs back in time.

First with the history answer scripted in the recording helper's shape (rows of winner changes
with `task_id` and `behavior_id`) on a real server whose stream brings the live part, to scrub
through it; then with the server's own history of a task that ran before the page opened.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import Browser, Route, expect

from tests.browser.harness import DESKTOP, Server, Watched, choose, open_page, wait_live

pytestmark = pytest.mark.browser


class History:
    """Answers the history as it would have been: a task that won drive from 0.2 t to 0.5 t."""

    def __init__(self, server: Server) -> None:
        self.server = server
        self.asked: list[str] = []
        self.t = 0.0

    def rows(self, route: Route) -> None:
        self.asked.append(route.request.url)
        self.t = httpx.get(self.server.url + "api/v1/time").json()["t"]
        rows: list[dict[str, Any]] = [
            {"t": 0.2 * self.t, "resource": "drive", "task": "yesterday", "behavior": "goto",
             "behavior_id": "old1:goto", "task_id": "old1"},
            {"t": 0.5 * self.t, "resource": "drive", "task": None, "behavior": None,
             "behavior_id": None, "task_id": None},
        ]  # fmt: skip
        route.fulfill(json=rows)

    def openapi(self, route: Route) -> None:
        spec = httpx.get(self.server.url + "openapi.json").json()
        spec["paths"].setdefault("/api/v1/auctions", {"get": {}})
        route.fulfill(json=spec)


@pytest.fixture
def history_page(
    browser: Browser, server: Server, request: pytest.FixtureRequest
) -> Iterator[tuple[Watched, History]]:
    history = History(server)
    w = open_page(browser, "about:blank", DESKTOP)
    w.page.route("**/api/v1/auctions?since=*", history.rows)
    w.page.route("**/openapi.json", history.openapi)
    w.page.goto(server.url)
    yield w, history
    w.context.close()


def test_the_winners_chart_starts_with_history_and_scrubs_back_to_it(
    history_page: tuple[Watched, History], artifacts: Path
) -> None:
    w, history = history_page
    page = w.page
    wait_live(page)
    page.wait_for_function("() => (window.abbra.chart.drawn?.drive || []).includes('yesterday')")
    assert len(history.asked) == 1 and "since=" in history.asked[0]
    start = page.evaluate("() => window.abbra.store.historyStart")
    assert start == pytest.approx(0.2 * history.t)
    seg = page.evaluate("() => window.abbra.store.history.drive[0]")
    assert (seg["task"], seg["label"]) == ("old1", "yesterday")
    assert seg["t1"] - seg["t0"] == pytest.approx(0.3 * history.t)
    at = start + 0.15 * history.t  # the right edge inside the old bar

    choose(page, "window-group", "60")
    scrub = page.locator("#winners-scrub")
    scrub.fill(str(at))
    expect(page.locator("#winners-live")).to_be_visible()
    expect(page.locator("#winners-at")).to_have_text(f"at {at:.1f} s")
    assert page.evaluate("() => window.abbra.chart.endT") == pytest.approx(at)
    assert "yesterday" in page.evaluate("() => window.abbra.chart.drawn.drive")
    shot = artifacts / "dashboard-winners-scrubbed.png"
    page.locator(".auctions-card").screenshot(path=str(shot))

    page.click("#winners-live")
    expect(page.locator("#winners-at")).to_have_text("live")
    assert page.evaluate("() => window.abbra.chart.endT") is None
    assert page.evaluate("() => window.abbra.contractErrors") == []
    w.assert_no_errors()


def test_a_page_opened_after_a_task_ran_shows_its_win_from_the_server_history(
    browser: Browser, server: Server
) -> None:
    with server.client() as http:
        task = http.post("api/v1/tasks", json={"kind": "goto", "target": {"x": 2.5, "y": 3.0},
                                               "label": "before-page"})  # fmt: skip
        task.raise_for_status()
        task_id = task.json()["id"]
        deadline = time.monotonic() + 60
        while http.get(f"api/v1/tasks/{task_id}").json()["status"] != "completed":
            assert time.monotonic() < deadline, "the task did not complete in 60 s"
            time.sleep(0.2)  # poll interval while the robot drives
    w = open_page(browser, server.url, DESKTOP)
    try:
        page = w.page
        wait_live(page)
        choose(page, "window-group", "0")  # all of it
        page.wait_for_function(
            "() => (window.abbra.chart.drawn?.drive || []).includes('before-page')"
        )
        seg = page.evaluate(
            "id => window.abbra.store.history.drive.find(s => s.task === id)", task_id
        )
        assert seg["t1"] is not None and seg["label"] == "before-page"  # closed, before the page
        assert page.evaluate("() => window.abbra.contractErrors") == []
        w.assert_no_errors()
    finally:
        w.context.close()
