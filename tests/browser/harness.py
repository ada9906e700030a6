"""The browser tests' harness: a real ``abbra serve`` on a free loopback port, pages that
record their console errors, and the gestures a person makes on the dashboard.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
from playwright.sync_api import Browser, BrowserContext, ConsoleMessage, Page, ViewportSize, expect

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
DESKTOP: ViewportSize = {"width": 1280, "height": 800}
PHONE: ViewportSize = {"width": 390, "height": 844}
#: Free points of the default world (away from walls and objects), to send the robot to.
FREE_POINTS = ((18.0, 13.0), (2.5, 3.0), (11.0, 3.0), (3.0, 6.5), (17.0, 9.0), (11.0, 9.5))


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
    extra: tuple[str, ...] = ()
    """More ``abbra serve`` options (``--robots 3`` for a fleet)."""

    def client(self) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=10.0)

    def start(self) -> None:
        """Start (or restart, on the same port and database) and wait until it answers."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("ABBRA_")}
        if self.token:
            env["ABBRA_API_TOKEN"] = self.token
        cmd = [sys.executable, "-m", "app.cli", "serve", "--port", str(self.port)]  # abbra serve
        cmd += ["--db", str(self.db), "--speed", "10", "--log-level", "warning", *self.extra]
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
            time.sleep(0.1)  # poll interval while the server starts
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


def start_server(folder: Path, token: str | None = None, extra: tuple[str, ...] = ()) -> Server:
    folder.mkdir(parents=True, exist_ok=True)
    port = free_port()
    server = Server(
        url=f"http://127.0.0.1:{port}/",
        port=port,
        db=folder / "abbra.db",
        log=folder / "serve.log",
        token=token,
        extra=extra,
    )
    server.start()
    return server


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


def wait_live(page: Page) -> None:
    expect(page.locator("#conn-pill")).to_have_attribute("data-state", "live")


def click_world(page: Page, x_m: float, y_m: float) -> None:
    """Click the map canvas at a point given in world metres."""
    px, py = page.evaluate("([x, y]) => window.abbra.mapView.toPx(x, y)", [x_m, y_m])
    page.locator("#map").click(position={"x": px, "y": py})


def choose(page: Page, group: str, value: str) -> None:
    page.locator(f"#{group} input[value='{value}']").check()


def task_row(page: Page, label: str) -> Any:
    return page.locator("li.task", has_text=label)


def far_points(page: Page, n: int) -> list[tuple[float, float]]:
    """The ``n`` free points farthest from where the robot is now (tests share one robot)."""
    pose = page.evaluate("() => window.abbra.store.robot.pose")
    return sorted(FREE_POINTS, key=lambda p: -math.hypot(p[0] - pose["x"], p[1] - pose["y"]))[:n]


def submit_goto(page: Page, x_m: float, y_m: float, label: str, deadline_s: str = "") -> str:
    """Place a goto on the map, submit it and return the new task's id."""
    choose(page, "task-filter", "all")
    choose(page, "kind-group", "goto")
    click_world(page, x_m, y_m)
    page.fill("#task-label", label)
    page.fill("#deadline", deadline_s)
    page.click("#submit-task")
    row = task_row(page, label)
    expect(row).to_have_count(1)
    task_id: str = row.get_attribute("data-task-id") or ""
    assert task_id
    return task_id
