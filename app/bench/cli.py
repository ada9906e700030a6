"""``abbra bench``: the benchmark verbs.

* ``abbra bench tsptw PATH... --policy NAME --reading offline|online [--json]``: decision
  quality on TSPTW instances (:mod:`app.bench.tsptw`).
* ``abbra bench all``: every benchmark in one table (:mod:`app.bench.suite`).
* ``abbra bench auction`` and ``abbra bench service`` come from
  :mod:`app.bench.arbiter_speed` and :mod:`app.bench.service_load`.

Heavy imports (numpy-heavy runners, OR-Tools) happen inside the command functions.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from typing import Any

#: Modules that add their own ``bench`` verbs through ``register(bench_subparsers)``.
VERB_MODULES = (
    "app.bench.arbiter_speed",
    "app.bench.service_load",
    "app.bench.fleet",
    "app.bench.map_speed",
    "app.bench.navigation",
    "app.bench.fleet_service",
    "app.robot.ros2.bench",
    "app.bench.soak",
    "app.bench.period",
)


def register(subparsers: Any) -> None:
    bench = subparsers.add_parser(
        "bench",
        help="benchmarks: decision quality (TSPTW) and speed",
        description="Benchmarks: decision quality on TSPTW instances (tsptw), speed "
        "(auction, service), everything in one table (all).",
    )
    sub = bench.add_subparsers(dest="bench_command", metavar="BENCH")
    sub.required = True

    p = sub.add_parser(
        "tsptw",
        help="run a policy over TSPTW instances (files or folders)",
        description="Decision quality on TSPTW instances: each customer is a visit task.",
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="instance files or folders of them")
    p.add_argument(
        "--policy",
        default="abbra",
        help="abbra | abbra-plus | nearest | edf | slack | ortools (also abbra-plus-arbiter, "
        "abbra-plus-noplan, ortools-soft); default abbra",
    )
    p.add_argument("--reading", default="offline", choices=("offline", "online"))
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--best-known", metavar="FILE", help="best-known costs (best_known_*.txt)")
    p.add_argument(
        "--ortools-time-limit",
        type=float,
        default=1.0,
        metavar="S",
        help="seconds per OR-Tools plan (default 1.0)",
    )
    p.add_argument(
        "--every",
        type=int,
        default=1,
        metavar="N",
        help="take every N-th instance (a representative subset)",
    )
    p.add_argument("--out", metavar="FILE", help="also write the JSON object to FILE")
    p.add_argument("--quiet", action="store_true", help="no per-instance lines")
    p.set_defaults(func=cmd_tsptw)

    a = sub.add_parser("all", help="every benchmark, one table (under 10 minutes)")
    a.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="TSPTW folder with Dumas/ etc. (default: ../shared/data/tsptw)",
    )
    a.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    a.add_argument("--out", metavar="FILE", help="also write the JSON rows to FILE")
    a.add_argument("--quick", action="store_true", help="smaller subsets (about a minute)")
    a.set_defaults(func=cmd_all)

    rb = sub.add_parser(
        "recording", help="the control loop's cycle time with and without recording"
    )
    rb.add_argument("--scenario", default="paper-3.3", help="a bundled name or a .toml file")
    rb.add_argument("--repeat", type=int, default=3)
    rb.add_argument("--json", action="store_true")
    rb.add_argument("--paced", action="store_true", help="the loop on its thread, as serve runs it")
    rb.add_argument("--seconds", type=float, default=20.0, help="--paced: wall seconds per mode")
    rb.add_argument("--speed", type=float, default=5.0, help="--paced: robot time per real second")
    rb.set_defaults(func=cmd_recording)

    r = sub.add_parser("report", help="Markdown tables from bench tsptw / fleet --json files")
    r.add_argument("files", nargs="+", metavar="FILE")
    r.add_argument("--plot", metavar="PNG", help="fleet files: missed %% and travel per class")
    r.set_defaults(func=cmd_report)

    for name in VERB_MODULES:
        importlib.import_module(name).register(sub)


def cmd_tsptw(args: argparse.Namespace) -> int:
    from app.bench.instances import InstanceError
    from app.bench.tsptw import Options, bench

    if not args.ortools_time_limit > 0:
        print("error: --ortools-time-limit must be positive", file=sys.stderr)
        return 2
    if args.every < 1:
        print("error: --every must be at least 1", file=sys.stderr)
        return 2

    def show(res: Any) -> None:
        if args.json or args.quiet:
            return
        ratio = "" if res.travel_ratio is None else f"  ratio {res.travel_ratio:.3f}"
        print(
            f"{res.name:<18} missed {res.missed:>3}/{res.tasks:<3}  travel {res.travel:8.1f}"
            f"{ratio}  decision {res.decision_ms_median:.3f} ms",
            flush=True,
        )

    try:
        summary = bench(
            args.paths,
            args.policy,
            args.reading,
            best_known_file=args.best_known,
            options=Options(ortools_time_limit_s=args.ortools_time_limit),
            every=args.every,
            on_result=show,
        )
    except (InstanceError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(summary)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")
    if args.json:
        print(text)
    else:
        print(human_summary(summary))
    return 0


def human_summary(s: dict[str, Any]) -> str:
    ratio = s["travel_ratio_median"]
    ratio_txt = "n/a (no best-known)" if ratio is None else f"{ratio:.3f}"
    return (
        f"{s['policy']} ({s['reading']}): {s['instances']} instances, {s['tasks']} tasks, "
        f"missed {s['missed']} ({s['missed_pct']:.2f}%), travel/best-known median {ratio_txt}, "
        f"lateness {s['lateness_total']:.1f}, decision median {s['decision_ms_median']:.3f} ms "
        f"(p99 {s['decision_ms_p99']:.3f}, max {s['decision_ms_max']:.1f}; CPU median "
        f"{s['decision_cpu_ms_median']:.3f}, max {s['decision_cpu_ms_max']:.1f}), "
        f"{s['wall_s']:.1f} s"
    )


def cmd_report(args: argparse.Namespace) -> int:
    from app.bench.report import main

    return main(args.files, args.plot)


def cmd_all(args: argparse.Namespace) -> int:
    from app.bench.suite import run_all

    return run_all(args)


def cmd_recording(args: argparse.Namespace) -> int:
    from app.recording.bench import bench_paced, bench_recording

    if args.paced:
        paced = bench_paced(args.scenario, args.seconds, args.speed)
        if args.json:
            print(json.dumps(paced))
        else:
            print(f"{paced['scenario']} paced at speed {paced['speed']:g}, {paced['seconds']:g} s:")
            for mode in ("off", "on", "on+foxglove"):
                print(f"  {mode:<11} " + ", ".join(f"{k} {v}" for k, v in paced[mode].items()))
        return 0
    out = bench_recording(args.scenario, args.repeat)
    if args.json:
        print(json.dumps(out))
    else:
        off, on = out["off"], out["on"]
        print(f"{out['scenario']}: {out['cycles']} cycles x {out['repeat']} runs each")
        for k in ("cycle_ms_mean", "cycle_ms_median", "cycle_ms_p99"):
            print(f"  {k:<16} off {off[k]:.4f}  on {on[k]:.4f}")
        print(
            f"  writer {on['writer_cpu_ms_per_frame']:.4f} ms CPU/frame, "
            f"{on['bytes_per_cycle']:.0f} B/cycle"
        )
    return 0
