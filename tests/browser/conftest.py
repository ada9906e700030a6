"""Fixtures for the dashboard's browser tests: Debian's Chromium driven by Playwright, and an
ABBRA server on a free loopback port.

Chromium is required: when it is missing these tests FAIL (``ABBRA_CHROMIUM`` names another
binary). Pages collect console errors and uncaught exceptions so every test can assert that
there were none.
"""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from playwright.sync_api import (
    Browser,
    BrowserContext,
    ConsoleMessage,
    Page,
    ViewportSize,
    sync_playwright,
)

from tests.browser.standin import create_standin

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
CHROMIUM_ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
DESKTOP: ViewportSize = {"width": 1280, "height": 800}
PHONE: ViewportSize = {"width": 390, "height": 844}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Server:
    """A running server: its base URL and an HTTP client for checking what the page did."""

    url: str
    token: str | None = None
    stop: Any = None

    def client(self) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=10.0)


def start_standin(token: str | None = None) -> Server:
    port = free_port()
    config = uvicorn.Config(
        create_standin(speed=10.0, token=token), host="127.0.0.1", port=port, log_level="warning"
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}/"
    for _ in range(200):
        try:
            if httpx.get(url + "healthz", timeout=0.5).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        threading.Event().wait(0.05)
    else:
        raise RuntimeError("the server did not come up")

    def stop() -> None:
        server.should_exit = True
        thread.join(timeout=10)

    return Server(url=url, token=token, stop=stop)


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = os.environ.get("ABBRA_CHROMIUM", "/usr/bin/chromium")
    if not Path(path).exists():
        pytest.fail(f"Chromium is required for the browser tests and {path} does not exist")
    return path


@pytest.fixture(scope="session")
def browser(chromium_path: str) -> Iterator[Browser]:
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    s = start_standin()
    yield s
    s.stop()


@dataclass
class Watched:
    """A page plus everything it complained about."""

    page: Page
    context: BrowserContext
    errors: list[str] = field(default_factory=list)

    def assert_no_errors(self, allow: tuple[str, ...] = ()) -> None:
        bad = [e for e in self.errors if not any(a in e for a in allow)]
        assert bad == [], f"console errors: {bad}"


def open_page(browser: Browser, url: str, viewport: ViewportSize, scale: float = 1) -> Watched:
    context = browser.new_context(viewport=viewport, device_scale_factor=scale)
    page = context.new_page()
    page.set_default_timeout(20_000)
    watched = Watched(page=page, context=context)

    def on_console(msg: ConsoleMessage) -> None:
        if msg.type == "error":
            watched.errors.append(msg.text)

    page.on("console", on_console)
    page.on("pageerror", lambda exc: watched.errors.append(f"uncaught: {exc}"))
    page.goto(url)
    return watched


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    report = yield
    if report.when == "call":
        item.stash[FAILED] = report.failed
    return report


FAILED = pytest.StashKey[bool]()


def close_page(w: Watched, request: pytest.FixtureRequest) -> None:
    """Close the page, first keeping a screenshot of it when the test failed."""
    if request.node.stash.get(FAILED, False):
        ARTIFACTS.mkdir(exist_ok=True)
        w.page.screenshot(path=str(ARTIFACTS / f"failed-{request.node.name}.png"), full_page=True)
    w.context.close()


@pytest.fixture
def desktop(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Watched]:
    w = open_page(browser, server.url, DESKTOP)
    yield w
    close_page(w, request)


@pytest.fixture
def phone(browser: Browser, server: Server, request: pytest.FixtureRequest) -> Iterator[Watched]:
    w = open_page(browser, server.url, PHONE, scale=2)
    yield w
    close_page(w, request)


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
