"""``abbra scenario list`` and ``abbra scenario run NAME_OR_PATH [--json] [--out DIR]``.

``run`` exits 0 when the scenario ran (whatever the robot achieved) and 2 when the file is
bad, with a message on stderr that starts with the field's path. ``--json`` prints exactly one
JSON object on stdout; ``--out DIR`` writes ``result.json``, ``trajectory.png`` and
``winners.png`` there. ``--bidding paper|plus`` makes every task bid that way.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("scenario", help="list and run the bundled or your own scenarios")
    sub = p.add_subparsers(dest="scenario_command", metavar="VERB")
    sub.required = True
    ls = sub.add_parser("list", help="list the bundled scenarios")
    ls.set_defaults(func=cmd_list)
    run = sub.add_parser("run", help="run a scenario headless in simulated time")
    run.add_argument("scenario", metavar="NAME_OR_PATH", help="a bundled name or a .toml file")
    run.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    run.add_argument("--out", metavar="DIR", help="write result.json and the two figures here")
    run.add_argument(
        "--bidding",
        choices=("paper", "plus"),
        help="how every task bids (default: as the file says, else paper): the paper's "
        "eqs. 5-7, or ABBRA-plus, which also weighs which deadlines serving a task first dooms",
    )
    run.add_argument(
        "--record",
        metavar="FILE.mcap",
        help="record every cycle to this MCAP file (abbra replay reads it)",
    )
    run.set_defaults(func=cmd_run)


def cmd_list(args: argparse.Namespace) -> int:
    from app.scenarios.loader import bundled_names, load_scenario

    for name in bundled_names():
        s = load_scenario(name)
        desc = " ".join(s.description.split())
        first = re.split(r"\.\s+(?=[A-Z])", desc)[0].rstrip(".")
        if len(first) > 100:
            first = first[:97] + "..."
        print(f"{name:<12} {first}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from app.scenarios.loader import ScenarioError, load_scenario

    try:
        scenario = load_scenario(args.scenario)
        for w in scenario.warnings:
            print(f"warning: {w}", file=sys.stderr)
        result = _run(scenario, args)
    except ScenarioError as exc:
        print(f"abbra scenario run: {exc}", file=sys.stderr)
        return 2
    data = result.to_dict()
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "result.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        from app.scenarios.plots import plot_trajectory, plot_winners

        plot_trajectory(result, out / "trajectory.png")
        plot_winners(result, out / "winners.png")
    if args.json:
        sys.stdout.write(json.dumps(data) + "\n")
    else:
        print(summary(data, args.out))
    return 0


def _run(scenario: Any, args: argparse.Namespace) -> Any:
    from app.scenarios.runner import build_world, run_scenario

    bidding = getattr(args, "bidding", None)
    if not getattr(args, "record", None):
        return run_scenario(scenario, bidding)
    from app.recording.session import scenario_recorder

    recorder = scenario_recorder(args.record, build_world(scenario))
    try:
        return run_scenario(scenario, bidding, on_cycle=recorder.record)
    finally:
        recorder.close()


def summary(data: dict[str, Any], out: str | None) -> str:
    lines = [
        f"scenario {data['scenario']}: {data['sim_time_s']:.1f} s simulated in "
        f"{data['wall_time_s']:.2f} s ({data['cycles']} cycles), {data['distance_m']:.1f} m driven",
        f"order:    {', '.join(data['order']) or '(none)'}",
    ]
    if data["missed"]:
        lines.append(f"missed:   {', '.join(data['missed'])}")
    if data.get("bidding", "paper") != "paper":
        lines.append(f"bidding:  {data['bidding']}")
    expect = data["expect"]
    if expect["order"] is not None:
        verdict = "matches" if data["matches_expect"] else "DIFFERS from"
        lines.append(f"expected: {', '.join(expect['order'])} ({verdict} the expectation)")
    lines.append("tasks:")
    for t in data["tasks"]:
        when = f"{t['completed_t']:.1f} s" if t["completed_t"] is not None else "-"
        dl = f", deadline {t['deadline_t']:.1f} s" if t["deadline_t"] is not None else ""
        late = " LATE" if t["late"] else ""
        lines.append(f"  {t['label']:<8} {t['kind']:<6} {t['status']:<10} {when}{dl}{late}")
    sw = ", ".join(f"{k} {v}" for k, v in data["switches"].items())
    lines.append(f"switches: {sw}")
    if out:
        lines.append(f"wrote {out}/result.json, trajectory.png, winners.png")
    return "\n".join(lines)
