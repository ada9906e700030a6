"""Fixtures for the dashboard's browser tests: Debian's Chromium driven by Playwright, and an
ABBRA server on a free loopback port.

Chromium is required: when it is missing these tests FAIL (``ABBRA_CHROMIUM`` names another
binary). Pages collect console errors and uncaught exceptions so every test can assert that
there were none.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import (
    Browser,
    BrowserContext,
    ConsoleMessage,
    Page,
    ViewportSize,
    expect,
    sync_playwright,
)

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts"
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
# The machine may be busy (2 cores shared): generous waits, never sleeps.
expect.set_options(timeout=20_000)

DESKTOP: ViewportSize = {"width": 1280, "height": 800}
PHONE: ViewportSize = {"width": 390, "height": 844}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass
class Server:
    """A real ``abbra serve`` process on a loopback port, and how to check what the page did."""

    url: str
    port: int
    db: Path
    log: Path
    token: str | None = None
    process: subprocess.Popen[bytes] | None = None

    def client(self) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=10.0)

    def start(self) -> None:
        """Start (or restart, on the same port and database) and wait until it answers."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("ABBRA_")}
        if self.token:
            env["ABBRA_API_TOKEN"] = self.token
        cmd = [sys.executable, "-m", "app.api", "serve", "--port", str(self.port)]
        cmd += ["--db", str(self.db), "--speed", "10", "--log-level", "warning"]
        with self.log.open("ab") as log:
            self.process = subprocess.Popen(cmd, stdout=log, stderr=log, env=env, cwd=REPO)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"abbra serve exited: {self.log.read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "healthz", timeout=0.5).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            threading.Event().wait(0.1)
        raise RuntimeError(f"abbra serve did not answer in 60 s: {self.log.read_text()[-2000:]}")

    def stop(self) -> None:
        if self.process is None or self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=5)


def start_server(folder: Path, token: str | None = None) -> Server:
    folder.mkdir(parents=True, exist_ok=True)
    port = free_port()
    server = Server(
        url=f"http://127.0.0.1:{port}/",
        port=port,
        db=folder / "abbra.db",
        log=folder / "serve.log",
        token=token,
    )
    server.start()
    return server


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
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = start_server(tmp_path_factory.mktemp("serve"))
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
