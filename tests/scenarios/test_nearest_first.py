"""Nearest first by true path distance, on seeded random layouts nobody tuned.

After every completion the drive goes to the remaining goal with the shortest path from
where the robot is (checked against the map's string-pulled path length, within 3 %).
"""

from __future__ import annotations

import math
import random

import pytest

from app.robot.map import GridMap
from app.scenarios.loader import parse_scenario
from app.scenarios.runner import build_world, run_scenario

WALLS = "[[6.0, 0.0, 6.0, 9.0], [12.0, 6.0, 12.0, 15.0], [14.0, 4.0, 19.0, 4.0]]"


def layout(rng: random.Random, k: int) -> str:
    text = f'name = "nearest-{k}"\nseed = {k}\nduration_s = 400\nmap_known = true\n'
    text += f"[world]\nsize = [20.0, 15.0]\nwalls = {WALLS}\n[robot]\npose = [1.5, 1.5, 0.0]\n"
    grid = GridMap.from_world(build_world(parse_scenario(text)), inflate_m=0.6)
    n = 0
    while n < 5:
        x, y = round(rng.uniform(1, 19), 1), round(rng.uniform(1, 14), 1)
        if grid.is_free(x, y):
            text += f'[[tasks]]\nlabel = "{n}"\nkind = "goto"\ntarget = [{x}, {y}]\n'
            n += 1
    return text


@pytest.mark.parametrize("k", range(6))
def test_next_goal_is_the_nearest_by_true_path(k: int) -> None:
    scenario = parse_scenario(layout(random.Random(2000 + k), k))
    result = run_scenario(scenario)
    assert sorted(result.order) == [str(i) for i in range(5)]
    grid = GridMap.from_world(build_world(scenario), inflate_m=0.4)
    targets = {t.label: t.target for t in scenario.tasks}
    where = {round(t, 3): (x, y) for t, x, y in result.trail}
    drive = [e for e in result.timeline if e["resource"] == "drive" and e["task"] is not None]
    checked = 0
    for e in drive:  # each time the drive changes hands to a goal
        done = {t.label for t in result.tasks if (t.completed_t or math.inf) <= e["t"] + 1e-9}
        remaining = [lab for lab in targets if lab not in done]
        if len(remaining) < 2:
            continue
        x, y = where[min(where, key=lambda s: abs(s - e["t"]))]
        paths = {}
        for lab in remaining:
            target = targets[lab]
            assert target is not None
            paths[lab] = grid.distances_from(*target).distance_to(x, y)
        assert paths[e["task"]] <= min(paths.values()) * 1.03 + 0.3, (e, paths)
        checked += 1
    assert checked >= 3
