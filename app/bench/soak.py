"""``abbra bench soak``: a long, steady load on a running service, and what it did to it.

Submits ``rate`` tasks per second (goto targets spread over the default world, a third of
them cancelled again) while ``clients`` stream readers stay connected, for ``minutes``;
then checks that every acknowledged task is still there and reports the server's own
figures from ``/metrics``: resident memory growth, loop jitter p99 (from the histogram
buckets), overruns and watchdog trips. Every loop is bounded in count and time; traffic goes
only to the URL given (loopback by default).

The fault suite runs a one-minute version; ``abbra bench soak --minutes 10`` is the real one.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import re
import time
from typing import Any

import httpx
from websockets.asyncio.client import connect

TARGETS = [(3.0 + (i % 7) * 1.5, 2.0 + (i % 5) * 1.5) for i in range(35)]


def parse_metrics(text: str) -> dict[str, float]:
    """``name{labels}`` -> value for every sample line of a Prometheus text page."""
    out: dict[str, float] = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            key, _, value = line.rpartition(" ")
            with contextlib.suppress(ValueError):
                out[key] = float(value)
    return out


def histogram_quantile(samples: dict[str, float], name: str, q: float) -> float | None:
    """The upper bound of the bucket holding quantile ``q`` of histogram ``name``."""
    buckets = []
    for key, count in samples.items():
        found = re.fullmatch(re.escape(name) + r'_bucket\{le="([^"]+)"\}', key)
        if found:
            buckets.append((float(found.group(1)), count))
    buckets.sort()
    if not buckets or buckets[-1][1] == 0:
        return None
    total = buckets[-1][1]
    for bound, count in buckets:
        if count >= q * total:
            return bound
    return buckets[-1][0]


def _delta_buckets(after: dict[str, float], before: dict[str, float]) -> dict[str, float]:
    return {k: v - before.get(k, 0.0) for k, v in after.items()}


async def _metrics(http: httpx.AsyncClient) -> dict[str, float]:
    return parse_metrics((await http.get("/metrics")).text)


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
        n = 0
        while (elapsed := time.monotonic() - t0) < seconds:
            x, y = TARGETS[n % len(TARGETS)]
            body = {"kind": "goto", "target": {"x": x, "y": y}, "label": f"soak-{n}"}
            try:
                r = await http.post("/api/v1/tasks", json=body)
            except httpx.HTTPError:
                refused += 1
            else:
                if r.status_code == 201:
                    acked.append(r.json()["id"])
                    if n % 3 == 2:
                        await http.delete(f"/api/v1/tasks/{acked[-1]}")
                else:
                    refused += 1
            n += 1
            await asyncio.sleep(max(0.0, n / rate_per_s - elapsed))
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
    delta = _delta_buckets(after, before)
    p99 = histogram_quantile(delta, "abbra_loop_jitter_seconds", 0.99)
    rss_key = "process_resident_memory_bytes"
    return {
        "seconds": round(time.monotonic() - t0, 1),
        "submitted": n,
        "acknowledged": len(acked),
        "refused": refused,
        "lost": len(set(acked) - listed),
        "stream_clients": stream_clients,
        "stream_frames": frames,
        "rss_start_mb": round(before.get(rss_key, 0.0) / 2**20, 1),
        "rss_end_mb": round(after.get(rss_key, 0.0) / 2**20, 1),
        "rss_growth_mb": round((after.get(rss_key, 0.0) - before.get(rss_key, 0.0)) / 2**20, 1),
        "jitter_p99_ms_at_most": None if p99 is None else p99 * 1000,
        "overruns": delta.get("abbra_loop_overruns_total", 0.0),
        "watchdog_trips": delta.get("abbra_watchdog_trips_total", 0.0),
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
