"""The bench rig for ``abbra bench service``: the server under test, load and stream clients.

:class:`ServerProcess` runs ``abbra serve`` in a subprocess on a free loopback port with a
fresh SQLite file and the active-task and rate limits raised (``ABBRA_*`` settings), so the
limits do not cap what is measured. :func:`submit_all` posts task bodies from several
concurrent httpx clients as fast as the service answers (``--client httpx``; the default,
``raw``, is the leaner generator in :mod:`app.bench.raw_http`); :class:`Watchers` keeps N raw
WebSocket readers attached to the stream, counting frames and bytes without decoding them,
so the rig spends as little CPU as it can on the machine it shares with the server.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import random
import socket
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from pathlib import Path
from typing import Any

READY_TIMEOUT_S = 60.0


@dataclass(frozen=True, slots=True)
class LoadConfig:
    posts: int = 10000
    """Enough for about ten seconds of load: some 200 cycles, so a p99 means something."""
    clients: int = 16
    """Concurrent connections. Each 201 waits for its store commit, so with few connections
    the server idles between commits (8: latency-bound, some 850/s at 70 % CPU)."""
    ws_clients: int = 50
    window_s: float = 10.0
    rate_hz: float = 20.0
    targets: int = 16
    """Distinct goto targets (the map caches one distance field per goal cell)."""
    keep_active: int = 20
    """When > 0, cancel the oldest bench tasks so at most this many stay active."""
    load_max_s: float = 60.0
    """A load phase stops sending after this long, whatever is left of its posts."""
    seed: int = 1
    client: str = "raw"
    """``raw``: the lean keep-alive generator (app.bench.raw_http); ``httpx``: the API client."""
    load_procs: int = 1
    """Processes the raw generator runs in (0: in the bench's own event loop)."""
    batches: int = 20
    """Requests of the ``batch`` phase, each ``batch_size`` task bodies."""
    batch_size: int = 1000
    phases: tuple[str, ...] = ("idle", "ws50", "load", "load+ws50", "batch")


# -- the server under test ------------------------------------------------------------------


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
    return port


class ServerProcess:
    """``abbra serve`` in a subprocess, ready when ``/healthz`` answers; stopped with SIGTERM."""

    def __init__(self, folder: Path, rate_hz: float, token: str | None, speed: float = 1.0) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.token = token
        self.log_path = folder / "server.log"
        env = dict(os.environ)
        env.update(
            ABBRA_MAX_ACTIVE_TASKS="1000000",
            ABBRA_RATE_LIMIT_PER_S="1000000",
            ABBRA_RATE_BURST="1000000",
            ABBRA_RATE_HZ=str(rate_hz),
        )
        env.pop("ABBRA_API_TOKEN", None)
        if token:
            env["ABBRA_API_TOKEN"] = token
        # ``python -m app.serve`` is ``abbra serve`` without the other sub-commands.
        argv = [sys.executable, "-m", "app.serve", "serve", "--port", str(self.port)]
        argv += ["--db", str(folder / "bench.db"), "--driver", "sim", "--rate-hz", str(rate_hz)]
        argv += ["--max-active-tasks", "1000000", "--rate-limit", "1000000"]
        argv += ["--log-level", "warning", "--speed", f"{speed:g}"]
        self._log = self.log_path.open("wb")
        self.process = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT, env=env)

    def cpu_s(self) -> float:
        """CPU seconds (user + system, all threads) the server and its loop process have
        used so far (Linux)."""
        pids = [self.process.pid]
        with contextlib.suppress(OSError):
            for task in Path(f"/proc/{self.process.pid}/task").iterdir():
                pids += [int(p) for p in (task / "children").read_text().split()]
        try:
            stats = [
                Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split() for pid in pids
            ]
        except OSError:
            return math.nan
        ticks = os.sysconf("SC_CLK_TCK")
        return sum(int(f[11]) + int(f[12]) for f in stats) / ticks

    def log_tail(self, lines: int = 15) -> str:
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(text[-lines:])

    async def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        import httpx

        deadline = time.monotonic() + timeout_s
        async with httpx.AsyncClient(base_url=self.url, timeout=2.0) as http:
            while time.monotonic() < deadline:
                if self.process.poll() is not None:
                    raise RuntimeError(f"the server exited early:\n{self.log_tail()}")
                with contextlib.suppress(httpx.TransportError):
                    if (await http.get("/healthz")).status_code == 200:
                        return
                await asyncio.sleep(0.05)  # polling a process that is starting up
        raise RuntimeError(f"the server was not ready within {timeout_s:g} s:\n{self.log_tail()}")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._log.close()


# -- load ------------------------------------------------------------------------------------


def _clear_of_walls(x: float, y: float, walls: list[list[float]], margin_m: float) -> bool:
    for x0, y0, x1, y1 in walls:
        dx, dy = x1 - x0, y1 - y0
        length2 = dx * dx + dy * dy
        u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / length2))
        if math.hypot(x - (x0 + u * dx), y - (y0 + u * dy)) < margin_m:
            return False
    return True


def task_bodies(world: dict[str, Any], config: LoadConfig, count: int) -> list[dict[str, Any]]:
    """``count`` goto bodies over ``config.targets`` free points of the map, seeded."""
    rng = random.Random(config.seed)
    width, height = (float(v) for v in world.get("size", (20.0, 15.0)))
    walls = [list(map(float, w)) for w in world.get("walls", [])]
    points: list[tuple[float, float]] = []
    while len(points) < config.targets:
        x, y = rng.uniform(1.0, width - 1.0), rng.uniform(1.0, height - 1.0)
        if _clear_of_walls(x, y, walls, margin_m=0.8):
            points.append((round(x, 2), round(y, 2)))
    bodies = []
    for k in range(count):
        x, y = points[k % len(points)]
        body: dict[str, Any] = {"kind": "goto", "target": {"x": x, "y": y}, "label": f"bench-{k}"}
        body["deadline_s"] = round(rng.uniform(300.0, 3000.0), 1)
        body["constraint"] = "preferred" if k % 2 else "critical"
        body["requester"] = "bench"
        bodies.append(body)
    return bodies


def batch_bodies(world: dict[str, Any], config: LoadConfig) -> list[list[dict[str, Any]]]:
    """The ``batch`` phase's requests: gotos whose critical deadline cannot be met, so each
    ends ``missed`` in its first cycle and the robot's table stays small (the arbiter's cost
    per active task is ``abbra bench auction``'s; this phase measures the intake)."""
    bodies = task_bodies(world, config, config.batches * config.batch_size)
    for body in bodies:
        body.update(deadline_s=0.01, constraint="critical")
    size = config.batch_size
    return [bodies[k : k + size] for k in range(0, len(bodies), size)]


async def paced(send: Callable[[int], Coroutine[Any, Any, None]], rate: float, count: int) -> float:
    """``send(0)`` ... ``send(count - 1)``, ``rate`` a second on a schedule (an open loop: a slow
    answer does not hold back the next request); waits for every one and returns the wall
    seconds taken."""
    start = time.perf_counter()
    pending: list[asyncio.Task[None]] = []
    for i in range(count):
        delay = start + i / rate - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)
        pending.append(asyncio.create_task(send(i)))
    await asyncio.gather(*pending)
    return time.perf_counter() - start


async def submit_batches(
    url: str, token: str | None, batches: list[list[dict[str, Any]]], connections: int = 2
) -> dict[str, Any]:
    """POST every batch to ``/api/v1/tasks:batch`` over ``connections`` keep-alive clients."""
    import httpx

    headers = {"Authorization": f"Bearer {token}"} if token else {}
    queue = iter(batches)
    latencies_s: list[float] = []
    statuses: Counter[int] = Counter()
    accepted = 0

    async def worker() -> None:
        nonlocal accepted
        async with httpx.AsyncClient(base_url=url, headers=headers, timeout=60.0) as http:
            for batch in queue:
                t0 = time.perf_counter()
                r = await http.post("/api/v1/tasks:batch", json=batch)
                latencies_s.append(time.perf_counter() - t0)
                statuses[r.status_code] += 1
                if r.status_code == 201:
                    accepted += len(r.json())

    t0 = time.perf_counter()
    await asyncio.gather(*(worker() for _ in range(connections)))
    wall_s = time.perf_counter() - t0
    latencies_s.sort()
    return {
        "batches": len(batches),
        "batch_size": len(batches[0]) if batches else 0,
        "clients": connections,
        "accepted": accepted,
        "wall_s": round(wall_s, 3),
        "per_s": round(accepted / wall_s, 1) if wall_s > 0 else 0.0,
        "latency_ms_p50": _ms(latencies_s, 0.5),
        "latency_ms_p99": _ms(latencies_s, 0.99),
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
    }


def _ms(sorted_s: list[float], q: float) -> float | None:
    if not sorted_s:
        return None
    return round(1000.0 * sorted_s[min(len(sorted_s) - 1, int(q * len(sorted_s)))], 2)


async def submit_all(
    url: str, token: str | None, bodies: list[dict[str, Any]], config: LoadConfig
) -> dict[str, Any]:
    """POST every body from ``config.clients`` concurrent clients; rate, latency, statuses."""
    from app.client import ApiError, AsyncAbbraClient, ServerUnreachable

    queue = iter(bodies)
    stop_at = time.perf_counter() + config.load_max_s
    latencies_s: list[float] = []
    statuses: Counter[int] = Counter()
    created: list[str] = []
    cancels = 0

    async def worker() -> None:
        nonlocal cancels
        async with AsyncAbbraClient(url, token=token, timeout_s=60.0) as client:
            for body in queue:
                started = time.perf_counter()
                if started > stop_at:
                    break
                try:
                    task = await client.submit(body)
                    statuses[201] += 1
                    created.append(str(task["id"]))
                except ApiError as err:
                    statuses[err.status] += 1
                except ServerUnreachable:
                    statuses[0] += 1
                latencies_s.append(time.perf_counter() - started)
                if config.keep_active and len(created) > config.keep_active:
                    with contextlib.suppress(ApiError):
                        await client.cancel_task(created.pop(0))
                        cancels += 1

    started = time.perf_counter()
    await asyncio.gather(*(worker() for _ in range(config.clients)))
    wall_s = time.perf_counter() - started
    latencies_s.sort()

    def pick(q: float) -> float:
        return latencies_s[min(len(latencies_s) - 1, int(q * len(latencies_s)))] * 1000.0

    return {
        "posts": sum(statuses.values()),
        "clients": config.clients,
        "accepted": statuses[201],
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
        "cancels": cancels,
        "wall_s": round(wall_s, 3),
        "per_s": round(statuses[201] / wall_s, 1) if wall_s > 0 else 0.0,
        "latency_ms_p50": round(pick(0.50), 2) if latencies_s else None,
        "latency_ms_p99": round(pick(0.99), 2) if latencies_s else None,
    }


class Watchers:
    """``count`` raw WebSocket readers of the stream, counting frames and bytes."""

    def __init__(self, url: str, token: str | None, count: int) -> None:
        from app.client.stream import stream_url

        self.url = stream_url(url)
        self.headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.count = count
        self.frames = 0
        self.bytes = 0
        self.failures = 0
        self._tasks: list[asyncio.Task[None]] = []
        self._ready = 0
        self._all_ready = asyncio.Event()

    async def _read(self) -> None:
        from websockets.asyncio.client import connect

        try:
            async with connect(
                self.url, additional_headers=self.headers, max_size=None, proxy=None
            ) as ws:
                first = True
                async for raw in ws:
                    self.frames += 1
                    self.bytes += len(raw)
                    if first:
                        first = False
                        self._ready += 1
                        if self._ready == self.count:
                            self._all_ready.set()
        except Exception:  # a failed reader is counted; the bench goes on
            self.failures += 1
            self._ready += 1
            if self._ready == self.count:
                self._all_ready.set()

    async def __aenter__(self) -> Watchers:
        self._tasks = [asyncio.create_task(self._read()) for _ in range(self.count)]
        await asyncio.wait_for(self._all_ready.wait(), timeout=60.0)
        self.frames = self.bytes = 0
        return self

    async def __aexit__(self, *exc: object) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
