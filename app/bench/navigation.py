"""``abbra bench navigation``: does a goto arrive, on layouts nobody tuned?

Each layout is a 20 x 14 m room with two to four random walls (a wall from the outer wall or
free-standing, 5 to 12 m long), a random start pose and a random goto target (seeded by the
layout's number). A layout counts when its target is outside every wall and the map says it
can be reached (the planning grid's path, at least a metre) from a start with room around it
(:data:`~app.robot.mapfile.START_CLEARANCE_M`); the run is the real loop of
``abbra scenario run`` (:func:`app.scenarios.runner.run_scenario`) with a budget of
:data:`BUDGET_S` robot seconds. Without a map (the default, the paper's phases 1-2) the robot
reacts to its range scan; ``--map-known`` plans on the map (phase 3, ``abbra serve``'s default).

It reports how many arrive, the median and worst ratio of the time taken to the shortest
path's time at full speed, and the layouts where the goto did not arrive (their numbers
rebuild them: ``--first N --layouts 1``). Numbers only: nothing here asserts a rate.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import time
from dataclasses import dataclass
from typing import Any

from app.behaviors import Library
from app.robot.driver import Pose
from app.robot.mapfile import START_CLEARANCE_M
from app.scenarios.fields import ScenarioError
from app.scenarios.loader import Scenario, parse_scenario
from app.scenarios.runner import build_world, check, run_scenario

WIDTH_M, HEIGHT_M = 20.0, 14.0
BUDGET_S = 900.0


@dataclass(frozen=True, slots=True)
class Layout:
    number: int
    scenario: Scenario
    path_m: float
    """The shortest path from the start to the target on the map."""


def layout(number: int, map_known: bool = False) -> Layout | None:
    """Layout ``number`` (``None`` when its start has no room, or its target is in a wall or
    cannot be reached)."""
    rng = random.Random(number)
    walls = []
    for _ in range(rng.randint(2, 4)):
        if rng.random() < 0.5:
            x = round(rng.uniform(4, WIDTH_M - 4), 1)
            y0 = 0.0 if rng.random() < 0.5 else round(rng.uniform(0, 5), 1)
            walls.append([x, y0, x, round(min(HEIGHT_M, y0 + rng.uniform(5, 10)), 1)])
        else:
            y = round(rng.uniform(3, HEIGHT_M - 3), 1)
            x0 = 0.0 if rng.random() < 0.5 else round(rng.uniform(0, 6), 1)
            walls.append([x0, y, round(min(WIDTH_M, x0 + rng.uniform(5, 12)), 1), y])
    start, goal = (
        (round(rng.uniform(1, WIDTH_M - 1), 1), round(rng.uniform(1, HEIGHT_M - 1), 1))
        for _ in range(2)
    )
    heading = round(rng.uniform(-math.pi, math.pi), 2)
    text = (
        f'name = "layout-{number}"\nseed = {number}\nduration_s = {BUDGET_S}\n'
        f"map_known = {'true' if map_known else 'false'}\ncontrol_period_s = 0.1\n"
        f"[world]\nsize = [{WIDTH_M}, {HEIGHT_M}]\nwalls = {walls}\n"
        f"[robot]\npose = [{start[0]}, {start[1]}, {heading}]\n"
        f'[[tasks]]\nlabel = "goal"\nkind = "goto"\ntarget = [{goal[0]}, {goal[1]}]\n'
    )
    try:
        scenario = parse_scenario(text)  # the start pose off every wall
        lib = Library(build_world(scenario), map_known=True)
        check(scenario, lib)  # the target too, as a scenario run checks it
    except ScenarioError:
        return None
    if lib.world.clearance(*start) < START_CLEARANCE_M:  # room for the robot to start
        return None
    path_m = lib.oracle.distance(Pose(*start, heading), *goal)
    return Layout(number, scenario, path_m) if math.isfinite(path_m) and path_m >= 1.0 else None


def bench(first: int, layouts: int, map_known: bool = False) -> dict[str, Any]:
    """Run layouts ``first`` ... until ``layouts`` of them count."""
    ratios: list[float] = []
    failed: list[dict[str, Any]] = []
    number, t0 = first, time.perf_counter()
    while len(ratios) + len(failed) < layouts:
        case = layout(number, map_known)
        number += 1
        if case is None:
            continue
        task = run_scenario(case.scenario).tasks[0]
        best_s = case.path_m / case.scenario.max_speed_mps
        if task.status == "completed" and task.completed_t is not None:
            ratios.append(task.completed_t / best_s)
        else:
            path_m = round(case.path_m, 1)
            failed.append({"layout": case.number, "status": task.status, "path_m": path_m})
    return {
        "map_known": map_known,
        "layouts": layouts,
        "first": first,
        "arrived": len(ratios),
        "arrived_pct": round(100 * len(ratios) / layouts, 1) if layouts else None,
        "time_ratio_median": round(statistics.median(ratios), 2) if ratios else None,
        "time_ratio_max": round(max(ratios), 2) if ratios else None,
        "failed": failed,
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def render(result: dict[str, Any]) -> str:
    mode = "map known" if result["map_known"] else "no map"
    lines = [
        f"ABBRA navigation ({mode}): {result['arrived']} of {result['layouts']} gotos arrived "
        f"({result['arrived_pct']} %) within {BUDGET_S:g} robot s, layouts from "
        f"{result['first']}, in {result['wall_s']} s",
        f"time / shortest path at full speed: median {result['time_ratio_median']}, "
        f"worst {result['time_ratio_max']}",
    ]
    for f in result["failed"]:
        lines.append(f"  not arrived: layout {f['layout']} ({f['status']}, path {f['path_m']} m)")
    return "\n".join(lines)


def register(bench_subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``abbra bench navigation`` to the ``bench`` sub-parsers."""
    p = bench_subparsers.add_parser(
        "navigation", help="does a goto arrive on random layouts (without a map by default)"
    )
    p.add_argument("--layouts", type=int, default=300, help="layouts that count (default 300)")
    p.add_argument("--first", type=int, default=100, help="number of the first layout")
    p.add_argument("--map-known", action="store_true", help="plan on the map (phase 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    if args.layouts < 1:
        print("abbra bench navigation: --layouts must be at least 1", flush=True)
        return 2
    result = bench(args.first, args.layouts, args.map_known)
    print(json.dumps(result) if args.json else render(result))
    return 0
