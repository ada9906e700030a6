"""The dashboard's connection states against servers of its own: a restart (disconnected,
reconnecting by itself, live again) and a server that requires an access token.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from tests.browser.harness import DESKTOP, Server, click_world, open_page, start_server, wait_live

pytestmark = pytest.mark.browser

#: What Chromium logs by itself while a server is down or refuses the stream handshake.
CONNECTION_NOISE = ("WebSocket connection to", "Failed to load resource", "net::ERR_")


@pytest.fixture
def own_server(tmp_path: Path) -> Iterator[Server]:
    s = start_server(tmp_path / "serve")
    yield s
    s.stop()


@pytest.fixture
def token_server(tmp_path: Path) -> Iterator[Server]:
    s = start_server(tmp_path / "serve", token="s3cret-token")
    yield s
    s.stop()


def test_the_page_reconnects_by_itself_after_the_server_restarts(
    browser: Browser, own_server: Server, artifacts: Path
) -> None:
    w = open_page(browser, own_server.url, DESKTOP)
    try:
        page = w.page
        wait_live(page)
        own_server.stop()
        expect(page.locator("#conn-pill")).to_have_attribute("data-state", "reconnecting")
        expect(page.locator("#banner")).to_contain_text("Connection lost")
        expect(page.locator("#map-overlay")).to_be_visible()
        expect(page.locator("#estop")).to_be_visible()
        page.screenshot(path=str(artifacts / "dashboard-reconnecting.png"))
        own_server.start()
        wait_live(page)
        expect(page.locator("#banner")).to_be_hidden()
        expect(page.locator("#map-overlay")).to_be_hidden()
        w.assert_no_errors(allow=CONNECTION_NOISE)
    finally:
        w.context.close()


def test_a_server_that_needs_a_token_gets_one_from_the_dialog(
    browser: Browser, token_server: Server
) -> None:
    w = open_page(browser, token_server.url, DESKTOP)
    try:
        page = w.page
        dialog = page.locator("#token-dialog")
        expect(dialog).to_be_visible()
        expect(page.locator("#conn-pill")).to_have_attribute("data-state", "auth")
        page.locator("#estop").click(trial=True)  # the dialog never blocks the emergency stop
        page.fill("#token-input", "s3cret-token")
        page.click("#token-save")
        wait_live(page)
        assert page.evaluate("() => localStorage.getItem('abbra.token')") == "s3cret-token"
        page.locator("#task-filter input[value='all']").check()
        click_world(page, 3.0, 6.5)
        page.fill("#task-label", "with-token")
        page.click("#submit-task")
        expect(page.locator("li.task", has_text="with-token")).to_have_count(1)
        with token_server.client() as http:
            labels = [t["label"] for t in http.get("api/v1/tasks").json()]
        assert "with-token" in labels
        w.assert_no_errors(allow=CONNECTION_NOISE)
    finally:
        w.context.close()
