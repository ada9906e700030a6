"""``abbra bench fleet-service``: the fleet service's own speed over a real nats-server.

For each fleet size (default 3, 10 and 50 agents, all on this machine): a private
nats-server, the fleet service and N agents in this process. The agents are the real
protocol endpoints (:class:`~app.fleet.agent.Agent`: heartbeats, JetStream orders, bids from
:class:`~app.fleet.plan.AgentPlan`) over in-memory robots (:class:`~app.fleet.memrobot.
MemoryRobot`), so the figures are the protocol's and the allocation's, not the simulator's.

* bid round latency: one :func:`~app.fleet.auction.bid_round` (request to the last of N
  replies), ``--rounds`` times, p50 and p99;
* requests over time: ``--paced`` tasks, one every ``1 / (0.8 N)`` s (about what the N
  robots serve), each followed by the fleet's re-plan (:mod:`app.fleet.replanner`, the
  online benchmark's ``allocation.replan``): re-plans made, tasks moved, CPU ms per re-plan,
  and that every task was completed exactly once by the robot that had it last;
* tasks allocated per second: ``--tasks`` sequential ``submit`` calls (round, award, commit
  to SQLite, order into JetStream, and the wait for the previous winner to have its task);
* death to re-award: the agent with the most open tasks goes silent; the time until every
  one of them has another robot (the heartbeat timeout, 2 s, is part of it).

Every wait is bounded; the server and the agents are stopped at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import random
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

SIZES = (3, 10, 50)


def register(bench_subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = bench_subparsers.add_parser(
        "fleet-service",
        help="the fleet service over NATS: allocations/s, bid round p50/p99, death to re-award",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--agents", type=int, nargs="+", default=list(SIZES), metavar="N")
    p.add_argument("--rounds", type=int, default=300, help="bid rounds per fleet size")
    p.add_argument("--paced", type=int, default=40, help="tasks submitted over time per size")
    p.add_argument("--tasks", type=int, default=300, help="tasks submitted per fleet size")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_fleet_service)


def cmd_fleet_service(args: argparse.Namespace) -> int:
    results = [
        asyncio.run(run_size(n, args.rounds, args.tasks, args.seed, args.paced))
        for n in args.agents
    ]
    if args.json:
        print(json.dumps({"bench": "fleet-service", "sizes": results}))
        return 0
    print(f"{'agents':>6} {'round p50 ms':>13} {'round p99 ms':>13} {'tasks/s':>8} "
          f"{'submit p50 ms':>14} {'death->re-award s':>18} {'held':>5} {'re-plans':>9} "
          f"{'moved':>6} {'re-plan ms p50':>15} {'once':>5}")  # fmt: skip
    for r in results:
        print(f"{r['agents']:>6} {r['round_p50_ms']:>13.2f} {r['round_p99_ms']:>13.2f} "
              f"{r['tasks_per_s']:>8.1f} {r['submit_p50_ms']:>14.2f} "
              f"{r['death_to_reaward_s']:>18.2f} {r['held']:>5} {r['replans']:>9} "
              f"{r['replan_moves']:>6} {r['replan_cpu_ms_p50'] or 0:>15.2f} "
              f"{r['paced_completed_once']:>5}")  # fmt: skip
    return 0


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


async def run_size(n: int, rounds: int, tasks: int, seed: int, paced: int = 0) -> dict[str, Any]:
    from app.fleet.agent import Agent
    from app.fleet.auction import bid_round
    from app.fleet.memrobot import MemoryRobot
    from app.fleet.natsserver import NatsServer
    from app.fleet.schemas import Point, TaskOrder
    from app.fleet.service import FleetService
    from app.store import Store

    rng, paced_rng = random.Random(seed), random.Random(seed + 1)
    with (
        tempfile.TemporaryDirectory(prefix="abbra-bench-fleet-") as tmp,
        NatsServer(Path(tmp) / "nats") as server,
    ):
        svc = FleetService(url=server.url, store=Store(Path(tmp) / "fleet.db"))
        await svc.start()
        runner = asyncio.create_task(svc.run())
        stop = asyncio.Event()
        robots: dict[str, MemoryRobot] = {}
        agents: dict[str, asyncio.Task[None]] = {}
        for k in range(n):
            rid = f"a{k}"
            robots[rid] = MemoryRobot(rid, (rng.uniform(0, 50), rng.uniform(0, 50)),
                                      time_speed=20.0, run_hz=20)  # fmt: skip
            agents[rid] = asyncio.create_task(
                Agent(robots[rid], url=server.url, robot_id=rid).run(stop)
            )

        def order(k: int, draw: random.Random = rng) -> TaskOrder:
            x, y = draw.uniform(0, 50), draw.uniform(0, 50)
            return TaskOrder(id=svc.new_id(), kind="goto", label=f"b{k}", target=Point(x=x, y=y))

        try:
            await _until(lambda: len(svc.robots.alive()) == n, 60.0)
            assert svc.nc is not None
            expected = set(robots)
            latencies: list[float] = []
            for k in range(rounds):
                got = await bid_round(svc.nc, order(k), expected=expected, timeout_s=2.0)
                if len(got.replies) == n:
                    latencies.append(got.latency_s)
            paced_ids = []
            for k in range(paced):
                # (its own draws: the burst below gets the same places with or without it)
                task, _ = await svc.submit(order(k, paced_rng), robot=None, key=None)
                paced_ids.append(task.id)
                await asyncio.sleep(1.0 / (0.8 * n))  # requests arriving over time
            await _until(lambda: all(svc.tasks[t].finished for t in paced_ids), 120.0)
            once = sum(
                svc.tasks[t].status == "completed"
                and [e["kind"] for e in svc.tasks[t].events].count("completed") == 1
                for t in paced_ids
            )
            paced_runs, paced_moved = svc.replanner.runs, svc.replanner.moved
            paced_ms = list(svc.replanner.cpu_ms)
            submits: list[float] = []
            t0 = time.perf_counter()
            for k in range(tasks):
                s0 = time.perf_counter()
                await svc.submit(order(k), robot=None, key=None)
                submits.append(time.perf_counter() - s0)
            elapsed = time.perf_counter() - t0
            load = {rid: 0 for rid in robots}
            for t in svc.tasks.values():
                if t.robot in load and not t.finished:
                    load[t.robot] += 1
            victim = max(load, key=lambda r: load[r])
            await robots[victim].estop()  # it keeps what it has
            mine = [t for t in svc.tasks.values() if t.robot == victim and not t.finished]
            await _until(lambda: all(t.acked for t in mine), 10.0)
            agents.pop(victim).cancel()
            d0 = time.perf_counter()
            await _until(
                # (a task whose completion was in flight when the robot stopped needs none)
                lambda: all(t.finished or t.robot not in (None, victim) for t in mine),
                30.0,
                lambda: [
                    (t.id, t.robot, t.status, t.attempt, [e["kind"] for e in t.events][-3:])
                    for t in mine
                    if t.robot in (None, victim)
                ][:5],
            )
            death_s = time.perf_counter() - d0
        finally:
            stop.set()
            await asyncio.gather(*agents.values(), return_exceptions=True)
            runner.cancel()
            with contextlib.suppress(BaseException):
                await runner
            await svc.close()
    return {
        "agents": n,
        "rounds": len(latencies),
        "round_p50_ms": round(1000 * statistics.median(latencies), 3),
        "round_p99_ms": round(1000 * _pct(latencies, 0.99), 3),
        "tasks": tasks,
        "tasks_per_s": round(tasks / elapsed, 1),
        "submit_p50_ms": round(1000 * statistics.median(submits), 3),
        "submit_p99_ms": round(1000 * _pct(submits, 0.99), 3),
        "held": len(mine),
        "death_to_reaward_s": round(death_s, 3),
        "paced": paced,
        "paced_completed_once": once,
        "replans": paced_runs,
        "replan_moves": paced_moved,
        "replan_cpu_ms_p50": round(statistics.median(paced_ms), 3) if paced_ms else None,
        "replan_cpu_ms_p99": round(_pct(paced_ms, 0.99), 3) if paced_ms else None,
        "replan_cpu_ms_max": round(max(paced_ms), 3) if paced_ms else None,
        "replans_all": svc.replanner.runs,
        "replans_skipped": svc.replanner.skipped,
        "replans_dropped": svc.replanner.dropped,
        "replan_moves_all": svc.replanner.moved,
    }


async def _until(check: Any, timeout_s: float, why: Any = None) -> None:
    """Poll ``check`` until it holds; after ``timeout_s`` a TimeoutError saying ``why()``."""
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            detail = "" if why is None else f": {why()}"
            raise TimeoutError(f"bench fleet-service: not done after {timeout_s} s{detail}")
        await asyncio.sleep(0.01)
