"""Fixtures for the dashboard's browser tests: Debian's Chromium driven by Playwright, and an
ABBRA server on a free loopback port.

Chromium is required: when it is missing these tests FAIL (``ABBRA_CHROMIUM`` names another
binary). Pages collect console errors and uncaught exceptions so every test can assert that
there were none.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, expect, sync_playwright

from tests.browser.harness import (
    ARTIFACTS,
    CHROMIUM_ARGS,
    DESKTOP,
    PHONE,
    Server,
    Watched,
    open_page,
    start_server,
)

# The machine may be busy (2 cores shared): generous waits, never sleeps.
expect.set_options(timeout=20_000)


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = os.environ.get("ABBRA_CHROMIUM", "/usr/bin/chromium")
    if not Path(path).exists():
        pytest.fail(f"Chromium is required for the browser tests and {path} does not exist")
    return path


@pytest.fixture(scope="module")
def browser(chromium_path: str) -> Iterator[Browser]:
    # Module scope: the sync API keeps an event loop running in this thread while it is
    # open, which would break every asyncio test that runs after the browser modules.
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    s = start_server(tmp_path_factory.mktemp("serve"))
    yield s
    s.stop()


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
