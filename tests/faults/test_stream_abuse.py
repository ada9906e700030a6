"""Stream abuse and load against a real server (issue 16, marked slow): 200 clients at
once, clients that never read, 1,000 reconnects and a one-minute soak. The loop keeps its
period (no watchdog trip, the robot stays ``running``), memory stays bounded, and every
acknowledged task is still there. The figures themselves come from ``abbra bench soak``."""

from __future__ import annotations

import asyncio
import contextlib
import time
from pathlib import Path

import httpx
import pytest
from websockets.asyncio.client import connect

from app.bench.soak import TARGETS
from tests.faults.conftest import Server, metric, start

pytestmark = pytest.mark.slow


def rss_mb(server: Server) -> float:
    for line in Path(f"/proc/{server.proc.pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def ws_url(server: Server) -> str:
    return f"ws://127.0.0.1:{server.port}/api/v1/stream"


async def test_two_hundred_clients_at_once_do_not_stall_the_loop(
    tmp_path: Path, servers: list[Server]
) -> None:
    server = start(servers, tmp_path / "s.db", "--max-streams-per-client", "500")
    trips = metric(server, "abbra_watchdog_trips_total")
    async with contextlib.AsyncExitStack() as stack:

        async def one() -> None:
            ws = await stack.enter_async_context(connect(ws_url(server), open_timeout=60))
            await asyncio.wait_for(ws.recv(), 60)

        for _ in range(2):  # two bursts of 200
            await asyncio.gather(*(one() for _ in range(200)))
            await stack.aclose()
    assert metric(server, "abbra_watchdog_trips_total") == trips
    assert httpx.get(f"{server.url}/api/v1/robot", timeout=30).json()["mode"] == "running"


async def test_clients_that_never_read_cost_bounded_memory(
    tmp_path: Path, servers: list[Server]
) -> None:
    server = start(servers, tmp_path / "n.db", "--speed", "5")
    async with contextlib.AsyncExitStack() as stack:
        for _ in range(20):  # connect, never read: their socket buffers fill, then their queues
            await stack.enter_async_context(connect(ws_url(server), max_queue=1))
        start_mb = rss_mb(server)
        reader = await stack.enter_async_context(connect(ws_url(server)))
        async with httpx.AsyncClient(base_url=server.url, timeout=30) as http:
            for n in range(400):
                x, y = TARGETS[n % len(TARGETS)]
                body = {"kind": "goto", "target": {"x": x, "y": y}, "label": f"t{n}"}
                assert (await http.post("/api/v1/tasks", json=body)).status_code == 201
                if n % 50 == 0:
                    await http.delete(
                        f"/api/v1/tasks/{(await http.get('/api/v1/tasks')).json()[0]['id']}"
                    )
        got = 0
        deadline = time.monotonic() + 30
        while got < 50 and time.monotonic() < deadline:
            await asyncio.wait_for(reader.recv(), 30)
            got += 1
        assert got == 50  # a reading client is still served
        assert rss_mb(server) - start_mb < 80
    assert httpx.get(f"{server.url}/api/v1/robot", timeout=30).json()["mode"] == "running"


async def test_a_thousand_reconnects_leave_nothing_behind(
    tmp_path: Path, servers: list[Server]
) -> None:
    server = start(servers, tmp_path / "c.db")
    for _ in range(50):  # warm up allocators before measuring
        async with connect(ws_url(server)) as ws:
            await asyncio.wait_for(ws.recv(), 30)
    start_mb = rss_mb(server)
    for _ in range(1000):
        async with connect(ws_url(server)) as ws:
            await asyncio.wait_for(ws.recv(), 30)
    deadline = time.monotonic() + 10
    while metric(server, "abbra_stream_clients") > 0 and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
    assert metric(server, "abbra_stream_clients") == 0
    assert rss_mb(server) - start_mb < 40


async def test_a_one_minute_soak_loses_nothing(tmp_path: Path, servers: list[Server]) -> None:
    from app.bench.soak import soak

    server = start(servers, tmp_path / "soak.db", "--speed", "5")
    report = await soak(server.url, seconds=60.0, rate_per_s=20.0, stream_clients=20)
    assert report["submitted"] >= 600 and report["lost"] == 0, report
    assert report["watchdog_trips"] == 0, report
    assert report["rss_growth_mb"] < 100, report
