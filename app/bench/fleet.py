"""``abbra bench fleet``: cross-robot allocation quality on Solomon VRPTW instances.

``abbra bench fleet PATH... --policy abbra-fleet|nearest|greedy-insertion|pyvrp
--reading offline|online [--robots K] [--pyvrp-seconds S] [--json]`` simulates each
instance (:mod:`app.bench.fleet_sim`) and prints one JSON object (the DESIGN.md contract:
``policy``, ``reading``, ``instances``, ``tasks``, ``robots_total``, ``missed``,
``missed_pct``, ``travel_ratio_median``, ``decision_ms_median``, ``per_instance``) plus
decision-time percentiles and per-class / per-size figures for the report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from app.bench.fleet_sim import FleetPolicy, FleetResult, Reading, simulate

POLICIES = ("abbra-fleet", "nearest", "greedy-insertion", "pyvrp")
#: PyVRP's time limit per solve when ``--pyvrp-seconds`` is not given, per reading.
PYVRP_DEFAULT_S = {"offline": 2.0, "online": 0.2}


def make_policy(name: str, reading: str, pyvrp_seconds: float | None, seed: int) -> FleetPolicy:
    from app.bench import fleet_policies as fp

    if name == "abbra-fleet":
        from app.fleet.allocation import OFFLINE, ONLINE

        return fp.AbbraFleetPolicy(settings=OFFLINE if reading == "offline" else ONLINE)
    if name == "greedy-insertion":
        return fp.GreedyInsertionPolicy()
    if name == "nearest":
        return fp.NearestPolicy()
    if name == "pyvrp":
        from app.bench.pyvrp_policy import PyVrpPolicy

        s = PYVRP_DEFAULT_S[reading] if pyvrp_seconds is None else pyvrp_seconds
        return PyVrpPolicy(s, online=reading == "online", seed=seed)
    raise ValueError(f"policy: unknown policy {name!r}; known: {', '.join(POLICIES)}")


def _pct(values: Sequence[float], q: float) -> float:
    if not values:
        return 0.0
    s = sorted(values)
    return s[min(len(s) - 1, int(q / 100.0 * len(s)))]


def _median(values: Sequence[float]) -> float | None:
    if not values:
        return None
    s = sorted(values)
    n = len(s)
    return s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2.0


def summarise(results: Sequence[FleetResult], policy: str, reading: str) -> dict[str, Any]:
    tasks = sum(r.tasks for r in results)
    missed = sum(r.missed for r in results)
    ratios = [x for r in results if (x := r.travel_ratio) is not None]
    ms = [x for r in results for x in r.award_ms]
    cpu = [x for r in results for x in r.award_cpu_ms]
    imp = [x for r in results for x in r.improve_ms]
    req = [x for r in results for x in r.request_ms]
    req_cpu = [x for r in results for x in r.request_cpu_ms]
    groups: dict[str, dict[str, Any]] = {}
    for key, pick in (("by_class", lambda r: r.klass), ("by_size", lambda r: str(r.tasks))):
        out: dict[str, Any] = {}
        for k in sorted({pick(r) for r in results}):
            rs = [r for r in results if pick(r) == k]
            t = sum(r.tasks for r in rs)
            m = sum(r.missed for r in rs)
            rr = [x for r in rs if (x := r.travel_ratio) is not None]
            mm = [x for r in rs for x in r.award_ms]
            med = _median(rr)
            out[k] = {
                "instances": len(rs),
                "tasks": t,
                "missed": m,
                "missed_pct": round(100.0 * m / t, 3) if t else 0.0,
                "travel": round(sum(r.travel for r in rs), 3),
                "travel_ratio_median": None if med is None else round(med, 4),
                "decision_ms_median": round(_median(mm) or 0.0, 4),
                "decision_ms_p99": round(_pct(mm, 99), 4),
            }
        groups[key] = out
    med = _median(ratios)
    return {
        "policy": policy,
        "reading": reading,
        "instances": len(results),
        "tasks": tasks,
        "robots_total": sum(r.robots for r in results),
        "missed": missed,
        "missed_pct": round(100.0 * missed / tasks, 3) if tasks else 0.0,
        "travel_total": round(sum(r.travel for r in results), 3),
        "travel_ratio_median": None if med is None else round(med, 4),
        "decision_ms_median": round(_median(ms) or 0.0, 4),
        "decision_ms_p99": round(_pct(ms, 99), 4),
        "decision_ms_max": round(max(ms, default=0.0), 3),
        "decision_cpu_ms_median": round(_median(cpu) or 0.0, 4),
        "improve_ms_median": round(_median(imp) or 0.0, 3),
        "improve_ms_p99": round(_pct(imp, 99), 3),
        "improvements": len(imp),
        "request_ms_median": round(_median(req) or 0.0, 3),
        "request_ms_p99": round(_pct(req, 99), 3),
        "request_cpu_ms_median": round(_median(req_cpu) or 0.0, 3),
        "request_cpu_ms_p99": round(_pct(req_cpu, 99), 3),
        "requests": len(req),
        "awards": len(ms),
        **groups,
        "per_instance": [r.to_dict() for r in results],
    }


def bench(
    paths: Sequence[str | Path],
    policy: str,
    reading: str,
    *,
    robots: int | None = None,
    pyvrp_seconds: float | None = None,
    every: int = 1,
    seed: int = 1,
    on_result: Callable[[FleetResult], None] | None = None,
) -> dict[str, Any]:
    """Load, run and summarise: the whole ``abbra bench fleet`` minus printing."""
    from app.bench.vrptw import load_vrptw, vrptw_files

    reading = Reading(reading).value
    make_policy(policy, reading, pyvrp_seconds, seed)  # unknown names fail before any work
    files = vrptw_files(paths)[:: max(1, every)]
    t0 = time.perf_counter()
    results: list[FleetResult] = []
    for f in files:
        res = simulate(
            load_vrptw(f), make_policy(policy, reading, pyvrp_seconds, seed), reading, robots
        )
        results.append(res)
        if on_result is not None:
            on_result(res)
    out = summarise(results, policy, reading)
    out["wall_s"] = round(time.perf_counter() - t0, 3)
    out["set"] = "+".join(dict.fromkeys(f.parent.name for f in files))
    if every > 1:
        out["every"] = every
    if robots is not None:
        out["robots_override"] = robots
    if policy == "pyvrp":
        out["pyvrp_seconds"] = PYVRP_DEFAULT_S[reading] if pyvrp_seconds is None else pyvrp_seconds
    return out


def register(sub: Any) -> None:
    p = sub.add_parser(
        "fleet",
        help="cross-robot allocation on VRPTW instances (Solomon, LKH-3 format)",
        description="Fleet allocation quality: K robots from the depot serve each customer "
        "as a visit task (speed 1, Euclidean, service time; deadline = due time).",
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="*.vrptw files or folders of them")
    p.add_argument("--policy", default="abbra-fleet", help=" | ".join(POLICIES))
    p.add_argument("--reading", default="offline", choices=("offline", "online"))
    p.add_argument(
        "--robots",
        type=int,
        default=None,
        metavar="K",
        help="robots per instance (default: K from the file name)",
    )
    p.add_argument(
        "--pyvrp-seconds",
        type=float,
        default=None,
        metavar="S",
        help="PyVRP time limit per solve (default 2.0 offline, 0.2 online)",
    )
    p.add_argument("--seed", type=int, default=1, help="PyVRP seed (default 1)")
    p.add_argument(
        "--every",
        type=int,
        default=1,
        metavar="N",
        help="take every N-th instance (a representative subset)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="FILE", help="also write the JSON object to FILE")
    p.add_argument("--quiet", action="store_true", help="no per-instance lines")
    p.set_defaults(func=cmd_fleet)


def cmd_fleet(args: argparse.Namespace) -> int:
    from app.bench.instances import InstanceError

    if args.policy not in POLICIES:
        print(
            f"error: unknown policy {args.policy!r}; known: {', '.join(POLICIES)}", file=sys.stderr
        )
        return 2
    if args.robots is not None and args.robots < 1:
        print("error: --robots must be at least 1", file=sys.stderr)
        return 2
    if args.pyvrp_seconds is not None and not args.pyvrp_seconds > 0:
        print("error: --pyvrp-seconds must be positive", file=sys.stderr)
        return 2
    if args.every < 1:
        print("error: --every must be at least 1", file=sys.stderr)
        return 2

    def show(r: FleetResult) -> None:
        if args.json or args.quiet:
            return
        ratio = "" if r.travel_ratio is None else f"  ratio {r.travel_ratio:.3f}"
        d = r.to_dict()
        print(
            f"{r.name:<16} missed {r.missed:>3}/{r.tasks:<3} robots {r.robots:>2}  travel "
            f"{r.travel:8.1f}{ratio}  decision {d['decision_ms_median']:.3f} ms",
            flush=True,
        )

    try:
        summary = bench(
            args.paths,
            args.policy,
            args.reading,
            robots=args.robots,
            pyvrp_seconds=args.pyvrp_seconds,
            every=args.every,
            seed=args.seed,
            on_result=show,
        )
    except (InstanceError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(summary)
    if args.out:
        Path(args.out).write_text(text + "\n")
    if args.json:
        print(text)
    else:
        ratio = summary["travel_ratio_median"]
        print(
            f"{summary['policy']} ({summary['reading']}): {summary['instances']} instances, "
            f"{summary['tasks']} tasks, missed {summary['missed']} "
            f"({summary['missed_pct']:.2f}%), travel/best-known median "
            f"{'n/a' if ratio is None else f'{ratio:.3f}'}, decision median "
            f"{summary['decision_ms_median']:.3f} ms (p99 {summary['decision_ms_p99']:.3f})"
        )
    return 0
