"""``abbra bench service``: how many tasks a second the service takes, and what it costs the loop.

It starts a real server (``abbra serve`` in a subprocess on a free loopback port, simulated
robot, a fresh SQLite file, the active-task and rate limits raised so they do not cap the
measurement) and measures in phases, reading the loop's own Prometheus histograms
(``abbra_cycle_seconds``, ``abbra_loop_jitter_seconds``) before and after each phase so every
phase reports only its own cycles:

- ``idle``: nothing but the loop;
- ``ws50``: 50 WebSocket clients attached and reading, a few tasks bidding;
- ``load``: N task submissions (``POST /api/v1/tasks``) over C concurrent connections
  (default 16), as fast as the service answers (closed loop); the sustained rate is accepted
  tasks / wall time. Every 201 waits for its task's store commit (durability), so with few
  connections the closed loop is bound by that latency rather than by the server's CPU.
  ``--client raw`` (default) is a lean keep-alive generator in its own process
  (``--load-procs``); ``--client httpx`` uses the project's client, which costs more CPU per
  request than the server does and so caps the rate on a small machine.
  By default the oldest bench tasks are cancelled beyond 20 active (``--keep-active``), because
  every active task bids every cycle: with thousands accumulating, the phase would measure the
  arbiter's cost per task rather than the HTTP path (``--keep-active 0`` measures exactly that);
- ``load+ws50``: the same load with the 50 stream clients attached;
- ``batch``: ``--batches`` requests of ``--batch-size`` tasks to ``POST /api/v1/tasks:batch``
  over two connections (tasks/s = accepted tasks / wall time).

Targets (:mod:`app.bench.service_report`): 400 single POSTs/s, 5,000 batched tasks/s, loop
jitter p99 under 2 ms. Quantiles come from histogram buckets (linear inside a bucket, like
Prometheus ``histogram_quantile``); the shares of wake-ups later than 2 and 5 ms are exact
(bucket bounds). The load generator shares the machine with the server, so on a small
machine it takes CPU from the loop it measures.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import secrets
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from app.bench.raw_http import submit_raw
from app.bench.service_report import (  # summary: the suite's entry point
    BATCH_TARGET_PER_S,
    JITTER_TARGET_S,
    SUBMIT_TARGET_PER_S,
    render,
)
from app.bench.service_rig import (
    LoadConfig,
    ServerProcess,
    Watchers,
    batch_bodies,
    submit_all,
    submit_batches,
    task_bodies,
)

# -- phases ----------------------------------------------------------------------------------


async def submit(
    url: str, token: str | None, bodies: list[dict[str, Any]], config: LoadConfig
) -> dict[str, Any]:
    """The load phase's POSTs with the configured generator (``raw`` or ``httpx``)."""
    if config.client == "httpx":
        return await submit_all(url, token, bodies, config)
    return await submit_raw(
        url,
        token,
        bodies,
        connections=config.clients,
        procs=config.load_procs,
        keep_active=config.keep_active,
        stop_after_s=config.load_max_s,
    )


def _loop_figures(before: str, after: str, seconds: float) -> dict[str, Any]:
    from app.client.metrics import parse

    old, new = parse(before), parse(after)
    cycle = new.histograms["abbra_cycle_seconds"] - old.histograms["abbra_cycle_seconds"]
    jitter = (
        new.histograms["abbra_loop_jitter_seconds"] - old.histograms["abbra_loop_jitter_seconds"]
    )

    def ms(value: float) -> float | None:
        return None if math.isnan(value) else round(value * 1000.0, 3)

    late = jitter.share_above(0.005)
    try:
        late2: float | None = jitter.share_above(JITTER_TARGET_S)
    except ValueError:  # not a bucket bound of this histogram
        late2 = None
    return {
        "seconds": round(seconds, 2),
        "cycles": int(cycle.total),
        "cycle_ms_p50": ms(cycle.quantile(0.50)),
        "cycle_ms_p99": ms(cycle.quantile(0.99)),
        "cycle_ms_mean": ms(cycle.mean),
        "jitter_ms_p50": ms(jitter.quantile(0.50)),
        "jitter_ms_p99": ms(jitter.quantile(0.99)),
        "jitter_over_5ms_pct": None if math.isnan(late) else round(100.0 * late, 2),
        "jitter_over_2ms_pct": None
        if late2 is None or math.isnan(late2)
        else round(100.0 * late2, 2),
        "overruns": int(
            new.value("abbra_loop_overruns_total") - old.value("abbra_loop_overruns_total")
        ),
        "stream_dropped": int(
            new.value("abbra_stream_dropped_total") - old.value("abbra_stream_dropped_total")
        ),
        "active_tasks": int(new.value("abbra_tasks_active")),
    }


@dataclass(frozen=True, slots=True)
class Mark:
    """What the meters read at one instant: the server's metrics, clocks and CPU times."""

    metrics: str
    wall_s: float
    server_cpu_s: float
    bench_cpu_s: float


async def mark(client: Any, server: ServerProcess) -> Mark:
    text = await client.metrics_text()
    return Mark(text, time.perf_counter(), server.cpu_s(), time.process_time())


def between(before: Mark, after: Mark) -> dict[str, Any]:
    seconds = after.wall_s - before.wall_s
    figures = _loop_figures(before.metrics, after.metrics, seconds)
    server_cpu = after.server_cpu_s - before.server_cpu_s
    figures["server_cpu_pct"] = round(100.0 * server_cpu / seconds, 1) if seconds > 0 else None
    figures["bench_cpu_pct"] = (
        round(100.0 * (after.bench_cpu_s - before.bench_cpu_s) / seconds, 1) if seconds else None
    )
    figures["server_cpu_s"] = round(server_cpu, 3)
    return figures


async def measure(server: ServerProcess, config: LoadConfig) -> dict[str, Any]:
    """Run the phases against a ready server."""
    from app.client import AsyncAbbraClient

    phases: list[dict[str, Any]] = []
    submissions: list[dict[str, Any]] = []
    batched: list[dict[str, Any]] = []
    async with AsyncAbbraClient(server.url, token=server.token, timeout_s=60.0) as client:
        world = await client.map()
        spare = iter(task_bodies(world, config, 2 * config.posts + 10))

        async def load(name: str, watchers: Watchers | None) -> dict[str, Any]:
            batch = [next(spare) for _ in range(config.posts)]
            before = await mark(client, server)
            result = await submit(server.url, server.token, batch, config)
            figures = between(before, await mark(client, server))
            if config.client == "raw" and config.load_procs > 0:  # CPU of the load processes
                extra = 100.0 * result["load_cpu_s"] / figures["seconds"]
                figures["bench_cpu_pct"] = round((figures["bench_cpu_pct"] or 0.0) + extra, 1)
            accepted = result["accepted"]
            cpu_s = figures["server_cpu_s"]
            result["per_server_cpu_s"] = round(accepted / cpu_s, 1) if cpu_s > 0 else None
            requests = accepted + result["cancels"]
            result["server_cpu_ms_per_request"] = (
                round(1000.0 * cpu_s / requests, 3) if requests else None
            )
            submissions.append({"phase": name, **result})
            if watchers is not None:
                figures |= _watch_figures(watchers, result["wall_s"])
            return figures

        async def window() -> dict[str, Any]:
            before = await mark(client, server)
            await asyncio.sleep(config.window_s)  # measuring a steady state means waiting
            return between(before, await mark(client, server))

        for name in config.phases:
            print(f"abbra bench service: phase {name} ...", file=sys.stderr, flush=True)
            if name == "idle":
                figures = await window()
            elif name == "ws50":
                for _ in range(10):  # a few tasks so that auctions have bids to show
                    await client.submit(next(spare))
                async with Watchers(server.url, server.token, config.ws_clients) as watchers:
                    figures = await window()
                figures |= _watch_figures(watchers, figures["seconds"])
            elif name == "load":
                figures = await load(name, None)
            elif name == "batch":
                batches = batch_bodies(world, config)
                before = await mark(client, server)
                result = await submit_batches(server.url, server.token, batches)
                figures = between(before, await mark(client, server))
                batched.append({"phase": name, **result})
            else:
                async with Watchers(server.url, server.token, config.ws_clients) as watchers:
                    figures = await load(name, watchers)
            phases.append({"name": name, **figures})
    return {"phases": phases, "submissions": submissions, "batches": batched}


def _watch_figures(watchers: Watchers, seconds: float) -> dict[str, Any]:
    per_client = watchers.frames / watchers.count / seconds if seconds > 0 else 0.0
    return {
        "ws_clients": watchers.count,
        "ws_failures": watchers.failures,
        "ws_msgs_per_client_s": round(per_client, 1),
        "ws_mb_per_s": round(watchers.bytes / seconds / 1e6, 2) if seconds > 0 else 0.0,
    }


# -- running and reporting -------------------------------------------------------------------


def machine() -> dict[str, Any]:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (math.nan,) * 3
    return {"cpus": os.cpu_count(), "load_avg": [round(v, 2) for v in load]}


async def run(config: LoadConfig) -> dict[str, Any]:
    """Start a server in a temporary folder, measure every phase, stop it; the result dict."""
    token = secrets.token_urlsafe(16)
    with tempfile.TemporaryDirectory(prefix="abbra-bench-") as folder:
        server = ServerProcess(Path(folder), config.rate_hz, token)
        try:
            await server.wait_ready()
            result = await measure(server, config)
        finally:
            server.stop()
    load_phase = next((s for s in result["submissions"] if s["phase"] == "load"), None)
    batch_phase = next(iter(result["batches"]), None)
    jitter = {p["name"]: p["jitter_ms_p99"] for p in result["phases"]}
    return {
        "benchmark": "service",
        "config": asdict(config),
        "machine": machine(),
        "note": "shared, noisy 2-core machine; the load generator runs on the same CPUs",
        **result,
        "targets": {
            "submissions_per_s": SUBMIT_TARGET_PER_S,
            "batch_tasks_per_s": BATCH_TARGET_PER_S,
            "jitter_ms_p99": JITTER_TARGET_S * 1000.0,
            "submissions_ok": bool(load_phase and load_phase["per_s"] >= SUBMIT_TARGET_PER_S),
            "batch_ok": None if batch_phase is None else batch_phase["per_s"] >= BATCH_TARGET_PER_S,
            "jitter_ok": {
                name: (value is not None and value < JITTER_TARGET_S * 1000.0)
                for name, value in jitter.items()
            },
        },
    }


def register(bench_subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``abbra bench service``."""
    p = bench_subparsers.add_parser(
        "service",
        help="task submissions/s over HTTP and the loop's jitter under load",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    defaults = LoadConfig()
    p.add_argument("--posts", type=int, default=defaults.posts, help="POSTs per load phase")
    p.add_argument("--clients", type=int, default=defaults.clients, help="concurrent clients")
    p.add_argument("--ws-clients", type=int, default=defaults.ws_clients)
    p.add_argument(
        "--window",
        type=float,
        default=defaults.window_s,
        metavar="S",
        help="seconds measured in the idle and ws phases",
    )
    p.add_argument("--rate-hz", type=float, default=defaults.rate_hz, help="loop rate")
    p.add_argument(
        "--targets",
        type=int,
        default=defaults.targets,
        help="distinct goto targets among the submitted tasks",
    )
    p.add_argument(
        "--keep-active",
        type=int,
        default=defaults.keep_active,
        metavar="N",
        help="cancel the oldest bench tasks beyond N active (0: never)",
    )
    p.add_argument(
        "--phases",
        default=",".join(defaults.phases),
        help="comma-separated subset of idle,ws50,load,load+ws50,batch",
    )
    p.add_argument(
        "--load-max-s",
        type=float,
        default=defaults.load_max_s,
        metavar="S",
        help="stop a load phase after S seconds even if posts are left",
    )
    p.add_argument("--batches", type=int, default=defaults.batches, help="batch requests")
    p.add_argument("--batch-size", type=int, default=defaults.batch_size, help="tasks per batch")
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument(
        "--client",
        choices=("raw", "httpx"),
        default=defaults.client,
        help="load generator: raw keep-alive HTTP/1.1 (lean) or the httpx API client",
    )
    p.add_argument(
        "--load-procs",
        type=int,
        default=defaults.load_procs,
        metavar="N",
        help="processes for the raw generator (0: in the bench process)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_main)


def config_from(args: argparse.Namespace) -> LoadConfig:
    """Check the options; ``ValueError`` names the bad one."""
    phases = tuple(part.strip() for part in args.phases.split(",") if part.strip())
    unknown = [name for name in phases if name not in LoadConfig().phases]
    if unknown or not phases:
        raise ValueError(
            f"--phases: unknown {unknown or 'none given'}; use idle,ws50,load,load+ws50,batch"
        )
    for name in ("posts", "clients", "ws_clients", "targets", "batches", "batch_size"):
        if getattr(args, name) <= 0:
            raise ValueError(f"--{name.replace('_', '-')}: must be positive")
    if args.keep_active < 0:
        raise ValueError("--keep-active: must be 0 or more")
    if args.load_procs < 0:
        raise ValueError("--load-procs: must be 0 or more")
    for name in ("window", "rate_hz", "load_max_s"):
        value = getattr(args, name)
        if not math.isfinite(value) or value <= 0:
            raise ValueError(f"--{name.replace('_', '-')}: must be a positive number")
    return LoadConfig(
        posts=args.posts,
        clients=args.clients,
        ws_clients=args.ws_clients,
        window_s=args.window,
        rate_hz=args.rate_hz,
        targets=args.targets,
        keep_active=args.keep_active,
        load_max_s=args.load_max_s,
        seed=args.seed,
        client=args.client,
        load_procs=args.load_procs,
        batches=args.batches,
        batch_size=args.batch_size,
        phases=phases,
    )


def _main(args: argparse.Namespace) -> int:
    try:
        config = config_from(args)
    except ValueError as err:
        print(f"abbra bench service: {err}", file=sys.stderr)
        return 2
    try:
        result = asyncio.run(run(config))
    except RuntimeError as err:
        print(f"abbra bench service: {err}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2) if args.json else render(result))
    return 0
