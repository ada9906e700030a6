"""``abbra bench soak``: a long, steady load on a running service, and what it did to it.

Submits ``rate`` tasks per second (goto targets spread over the default world, a third of
them cancelled again) while ``clients`` stream readers stay connected, for ``minutes``;
then checks that every acknowledged task is still there and reports the server's own
figures from ``/metrics`` (read with :mod:`app.client.metrics`): resident memory growth,
loop jitter p99 (interpolated in the histogram's buckets, as Prometheus does), overruns and
watchdog trips. Every loop is bounded in count and time; traffic goes only to the URL given
(loopback by default).

The fault suite runs a one-minute version; ``abbra bench soak --minutes 10`` is the real one.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import time
from typing import Any

import httpx
from websockets.asyncio.client import connect

from app.bench.service_rig import paced
from app.client.metrics import Metrics, parse

TARGETS = [(3.0 + (i % 7) * 1.5, 2.0 + (i % 5) * 1.5) for i in range(35)]


async def _metrics(http: httpx.AsyncClient) -> Metrics:
    return parse((await http.get("/metrics")).text)


async def soak(
    url: str, *, seconds: float, rate_per_s: float = 20.0, stream_clients: int = 20
) -> dict[str, Any]:
    """Run the soak against ``url``; the report as a dict (see the module docstring)."""
    ws_url = url.replace("http", "ws", 1) + "/api/v1/stream"
    acked: list[str] = []
    refused = 0
    frames = 0
    stop = asyncio.Event()

    async def reader() -> None:
        nonlocal frames
        with contextlib.suppress(Exception):
            async with connect(ws_url, open_timeout=30) as ws:
                while not stop.is_set():
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(ws.recv(), 1.0)
                        frames += 1

    async with httpx.AsyncClient(base_url=url, timeout=30) as http:
        before = await _metrics(http)
        readers = [asyncio.create_task(reader()) for _ in range(stream_clients)]
        t0 = time.monotonic()
        count = int(rate_per_s * seconds)

        async def post(n: int) -> None:
            nonlocal refused
            x, y = TARGETS[n % len(TARGETS)]
            body = {"kind": "goto", "target": {"x": x, "y": y}, "label": f"soak-{n}"}
            try:
                r = await http.post("/api/v1/tasks", json=body)
            except httpx.HTTPError:
                refused += 1
                return
            if r.status_code != 201:
                refused += 1
                return
            acked.append(task_id := r.json()["id"])
            if n % 3 == 2:
                await http.delete(f"/api/v1/tasks/{task_id}")

        await paced(post, rate_per_s, count)
        stop.set()
        await asyncio.gather(*readers, return_exceptions=True)
        after = await _metrics(http)
        listed: set[str] = set()
        offset = 0
        while True:  # page over every task the server has
            page = (
                await http.get("/api/v1/tasks", params={"limit": 1000, "offset": offset})
            ).json()
            listed.update(t["id"] for t in page)
            if len(page) < 1000:
                break
            offset += 1000
    jitter = (
        after.histograms["abbra_loop_jitter_seconds"]
        - before.histograms["abbra_loop_jitter_seconds"]
    )

    def grew(name: str) -> float:
        return after.value(name) - before.value(name)

    rss_start, rss_end = (m.value("process_resident_memory_bytes") / 2**20 for m in (before, after))
    return {
        "seconds": round(time.monotonic() - t0, 1),
        "submitted": count,
        "acknowledged": len(acked),
        "refused": refused,
        "lost": len(set(acked) - listed),
        "stream_clients": stream_clients,
        "stream_frames": frames,
        "rss_start_mb": round(rss_start, 1),
        "rss_end_mb": round(rss_end, 1),
        "rss_growth_mb": round(rss_end - rss_start, 1),
        "jitter_p99_ms": round(jitter.quantile(0.99) * 1000, 3),
        "overruns": grew("abbra_loop_overruns_total"),
        "watchdog_trips": grew("abbra_watchdog_trips_total"),
    }


def register(sub: Any) -> None:
    p = sub.add_parser("soak", help="a long steady load on a running service (default 10 min)")
    p.add_argument("--url", default="http://127.0.0.1:8000")
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--rate", type=float, default=20.0, help="tasks per second")
    p.add_argument("--clients", type=int, default=20, help="stream clients")
    p.set_defaults(func=cmd_soak)


def cmd_soak(args: argparse.Namespace) -> int:
    report = asyncio.run(
        soak(args.url, seconds=args.minutes * 60, rate_per_s=args.rate, stream_clients=args.clients)
    )
    print(json.dumps(report, indent=2))
    return 0 if report["lost"] == 0 else 1
