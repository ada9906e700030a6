"""Fixtures for the fleet tests: a real nats-server on a free loopback port, a fleet service on
it (:mod:`tests.fleet.rig`), and polling.

Every server a test starts is stopped by its fixture; every wait is a poll with a deadline.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Iterator
from pathlib import Path

import pytest

from app.fleet.natsserver import NatsServer
from tests.fleet.rig import Fleet, start_service, stop_service


@pytest.fixture
def nats_server(tmp_path: Path) -> Iterator[NatsServer]:
    server = NatsServer(tmp_path / "nats").start()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
async def fleet(nats_server: NatsServer, tmp_path: Path) -> AsyncIterator[Fleet]:
    """A fleet service on the test's nats-server; agents come with ``add_agent``."""
    svc, runner = await start_service(nats_server.url, tmp_path / "fleet.db")
    f = Fleet(nats_server.url, tmp_path / "fleet.db", svc, runner)
    try:
        yield f
    finally:
        for _, stop, _task in f.agents.values():
            stop.set()
        await asyncio.gather(*(t for _, _, t in f.agents.values()), return_exceptions=True)
        await stop_service(f.svc, f.runner)


async def until(
    check: Callable[[], bool], timeout_s: float = 10.0, what: str = "condition"
) -> float:
    """Poll ``check`` (every 20 ms) until it holds; the seconds it took, or AssertionError."""
    t0 = time.monotonic()
    while not check():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.02)
    return time.monotonic() - t0


async def until_async(
    check: Callable[[], Awaitable[bool]], timeout_s: float = 10.0, what: str = "condition"
) -> None:
    t0 = time.monotonic()
    while not await check():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.05)
