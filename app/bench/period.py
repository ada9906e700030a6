"""``abbra bench period``: does the loop hold its period with many active tasks, fast?

Issue 16's case: ``abbra serve --speed 20`` (20 cycles of 50 robot-ms in each 50 ms wall
tick, 400 cycles per wall second, 2.5 ms per cycle) with 1,000 active gotos, and during a
burst of 200 stream clients connecting at once. The bench starts a server (the rig of
``abbra bench service``), fills the table through ``tasks:batch`` and reads the loop's own
Prometheus counters in phases:

* ``held``: the robot e-stopped, so every task stays active: the arbiter's full cost;
* ``burst``: the same, while ``--burst`` stream clients connect at once and stay;
* ``running``: released: the robot serves the tasks (the table shrinks as they complete);
* ``steady``: released, ``--rate`` POSTs per second (each with a cancel of an older bench
  task, so the table stays full), as people and scripts send them;
* ``load``: released, 4 connections POST and cancel as fast as the server answers (a
  closed loop that takes all the CPU the loop leaves).

For each phase: cycles per wall second against the nominal rate, overruns, watchdog trips,
cycle p50 / p99 and wake-up jitter p99. Numbers only: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import secrets
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from app.bench.service_load import between, mark
from app.bench.service_rig import (
    LoadConfig,
    ServerProcess,
    Watchers,
    paced,
    submit_batches,
    task_bodies,
)

PHASES = ("held", "burst", "running", "steady", "load")


async def measure(server: ServerProcess, args: argparse.Namespace) -> list[dict[str, Any]]:
    from app.client import AsyncAbbraClient

    config = LoadConfig(targets=args.targets, seed=1, clients=4, keep_active=args.active)
    rows: list[dict[str, Any]] = []
    async with AsyncAbbraClient(server.url, token=server.token, timeout_s=120.0) as client:
        world = await client.map()
        bodies = task_bodies(world, config, args.active + args.posts)
        await client.estop()
        batches = [bodies[k : min(k + 1000, args.active)] for k in range(0, args.active, 1000)]
        await submit_batches(server.url, server.token, batches, connections=1)
        spare = bodies[args.active :]

        async def window(seconds: float) -> dict[str, Any]:
            before = await mark(client, server)
            await asyncio.sleep(seconds)  # a steady state is measured by waiting through it
            return between(before, await mark(client, server))

        for name in args.phases:
            print(f"abbra bench period: phase {name} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            before = await mark(client, server)
            extra: dict[str, Any] = {}
            if name == "held":
                figures = await window(args.window)
            elif name == "burst":
                async with Watchers(server.url, server.token, args.burst) as watchers:
                    extra["connect_s"] = round(time.perf_counter() - t0, 2)
                    figures = between(before, await mark(client, server))
                    figures = _merge(figures, await window(args.window))
                extra["ws_failures"] = watchers.failures
            elif name == "running":
                await client.release()
                figures = await window(args.window)
            elif name == "steady":
                await client.release()
                paced = await paced_posts(client, spare, args.rate, args.window)
                spare = spare[paced.pop("sent") :]
                figures = between(before, await mark(client, server))
                extra |= paced
            else:
                from app.bench.service_load import submit

                load = LoadConfig(clients=4, keep_active=args.active, load_max_s=args.window)
                result = await submit(server.url, server.token, spare, load)
                figures = between(before, await mark(client, server))
                extra["posts_per_s"] = result["per_s"]
                extra["post_ms_p50"] = result["latency_ms_p50"]
                extra["post_ms_p99"] = result["latency_ms_p99"]
            after = await client.metrics_text()
            extra["watchdog_trips"] = _value(after, "abbra_watchdog_trips_total") - _value(
                before.metrics, "abbra_watchdog_trips_total"
            )
            rows.append({"name": name, **figures, **extra})
    return rows


async def paced_posts(
    client: Any, bodies: list[dict[str, Any]], rate: float, seconds: float
) -> dict[str, Any]:
    """POST ``rate`` bodies per second for ``seconds`` (each one cancels the task posted
    ten before it); latency of the POSTs, and how many were sent."""
    from app.client import ApiError

    latencies: list[float] = []
    created: list[str] = []

    async def one(body: dict[str, Any]) -> None:
        t0 = time.perf_counter()
        task = await client.submit(body)
        latencies.append(time.perf_counter() - t0)
        created.append(str(task["id"]))
        if len(created) > 10:
            with contextlib.suppress(ApiError):  # it may have finished meanwhile
                await client.cancel_task(created.pop(0))

    count = min(len(bodies), int(rate * seconds))
    wall = await paced(lambda i: one(bodies[i]), rate, count)
    latencies.sort()

    def ms(q: float) -> float | None:
        return round(1000 * latencies[int(q * (len(latencies) - 1))], 2) if latencies else None

    return {
        "sent": count,
        "posts_per_s": round(count / wall, 1) if wall > 0 else None,
        "post_ms_p50": ms(0.5),
        "post_ms_p99": ms(0.99),
    }


def _merge(connect: dict[str, Any], steady: dict[str, Any]) -> dict[str, Any]:
    """The burst phase: the steady window's figures, with the connection part's overruns."""
    out = dict(steady)
    out["overruns"] = steady["overruns"] + connect["overruns"]
    out["connect_cycles"] = connect["cycles"]
    return out


def _value(text: str, name: str) -> float:
    from app.client.metrics import parse

    return parse(text).value(name)


async def run(args: argparse.Namespace) -> dict[str, Any]:
    token = secrets.token_urlsafe(16)
    with tempfile.TemporaryDirectory(prefix="abbra-period-") as folder:
        server = ServerProcess(Path(folder), 20.0, token, speed=args.speed)
        try:
            await server.wait_ready()
            phases = await measure(server, args)
        finally:
            server.stop()
    nominal = 20.0 * args.speed
    for p in phases:
        p["cycles_per_s"] = round(p["cycles"] / p["seconds"], 1) if p["seconds"] else None
        p["cycles_share_pct"] = (
            round(100.0 * p["cycles_per_s"] / nominal, 1) if p["cycles_per_s"] else None
        )
    return {"speed": args.speed, "nominal_cycles_per_s": nominal, "phases": phases}


COLUMNS = (
    ("phase", "name"),
    ("s", "seconds"),
    ("cycles/s", "cycles_per_s"),
    ("% nominal", "cycles_share_pct"),
    ("overruns", "overruns"),
    ("watchdog", "watchdog_trips"),
    ("cycle p50 ms", "cycle_ms_p50"),
    ("cycle p99 ms", "cycle_ms_p99"),
    ("jitter p99 ms", "jitter_ms_p99"),
    ("active", "active_tasks"),
    ("posts/s", "posts_per_s"),
    ("POST p50 ms", "post_ms_p50"),
    ("POST p99 ms", "post_ms_p99"),
)


def render(result: dict[str, Any]) -> str:
    head = (
        f"ABBRA loop period: --speed {result['speed']:g}, nominal "
        f"{result['nominal_cycles_per_s']:g} cycles per wall second\n"
    )
    rows = [[name for name, _ in COLUMNS]]
    rows += [
        ["-" if p.get(k) is None else str(p.get(k)) for _, k in COLUMNS] for p in result["phases"]
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(COLUMNS))]
    lines = ["  ".join(cell.rjust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    return head + "\n".join(lines)


def register(sub: Any) -> None:
    p = sub.add_parser("period", help="the loop's period with many active tasks at --speed")
    p.add_argument("--speed", type=float, default=20.0)
    p.add_argument("--active", type=int, default=1000, help="active gotos to hold")
    p.add_argument("--targets", type=int, default=200, help="distinct goto targets")
    p.add_argument("--window", type=float, default=10.0, help="seconds per phase")
    p.add_argument("--burst", type=int, default=200, help="stream clients of the burst phase")
    p.add_argument("--posts", type=int, default=4000, help="most POSTs of the load phase")
    p.add_argument("--rate", type=float, default=20.0, help="POSTs per second (steady phase)")
    p.add_argument("--phases", type=_phases, default=PHASES, help=",".join(PHASES))
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_period)


def _phases(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in PHASES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown phases {unknown}; use {','.join(PHASES)}")
    return names


def cmd_period(args: argparse.Namespace) -> int:
    result = asyncio.run(run(args))
    print(json.dumps(result, indent=2) if args.json else render(result))
    return 0
