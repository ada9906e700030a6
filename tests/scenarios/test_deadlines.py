"""Deadlines on layouts nobody tuned: tight critical goals are met, infeasible ones dropped.

Random (seeded) layouts: five goals, one with a critical "finish by" deadline between 1.25
and 2 times its straight-line travel time (plus 3 s), with the map known and the drop policy.
Each such task must either complete before its deadline or, when the true path does not fit,
be dropped as missed at once; never completed late, never dropped half-way.
"""

from __future__ import annotations

import math
import random

import pytest

from app.behaviors import Library
from app.robot.driver import Pose
from app.scenarios.loader import parse_scenario
from app.scenarios.runner import build_world, run_scenario


def layout(rng: random.Random, k: int) -> tuple[str, int]:
    world = "[world]\nsize = [20.0, 15.0]\nwalls = [[10.0, 0.0, 10.0, 7.0]]\n"
    head = f'name = "deadline-{k}"\nseed = {k}\nduration_s = 300\nmap_known = true\n'
    head += 'late_policy = "drop"\n' + world + "[robot]\npose = [1.0, 1.0, 0.0]\n"
    points = []
    while len(points) < 5:
        p = (round(rng.uniform(1, 19), 1), round(rng.uniform(1, 14), 1))
        if abs(p[0] - 10.0) > 0.8 or p[1] > 7.8:
            points.append(p)
    critical = rng.randrange(5)
    window = math.dist((1.0, 1.0), points[critical]) * rng.uniform(1.25, 2.0) + 3.0
    tasks = ""
    for i, (x, y) in enumerate(points):
        tasks += f'[[tasks]]\nlabel = "{i}"\nkind = "goto"\ntarget = [{x}, {y}]\n'
        if i == critical:
            tasks += f"deadline_s = {window:.1f}\n"
    return head + tasks, critical


@pytest.mark.parametrize("k", range(8))
def test_critical_deadline_is_met_or_dropped_at_once(k: int) -> None:
    text, critical = layout(random.Random(1000 + k), k)
    scenario = parse_scenario(text)
    result = run_scenario(scenario)
    task = result.tasks[critical]
    assert task.deadline_t is not None
    if task.status == "missed":
        # only when the true path could not make it from the start
        lib = Library(build_world(scenario), map_known=True)
        target = scenario.tasks[critical].target
        assert target is not None
        path_s = lib.oracle.distance(Pose(1.0, 1.0, 0.0), *target) / scenario.max_speed_mps
        assert path_s > task.deadline_t - 1.0
        assert task.finished_t is not None and task.finished_t <= 1.0
    else:
        assert task.status == "completed"
        assert task.completed_t is not None and task.completed_t <= task.deadline_t
        assert not task.late
    assert len(result.order) + len(result.missed) == 5


def test_a_preferred_deadline_is_reported_preferred_and_finishes_late() -> None:
    text = (
        'name = "preferred"\nseed = 1\nduration_s = 120\nmap_known = true\nlate_policy = "drop"\n'
        "[world]\nsize = [20.0, 15.0]\n[robot]\npose = [1.0, 1.0, 0.0]\n"
        '[[tasks]]\nlabel = "far"\nkind = "goto"\ntarget = [18.0, 13.0]\n'
        'deadline_s = 5\nconstraint = "preferred"\n'
        '[[tasks]]\nlabel = "near"\nkind = "goto"\ntarget = [3.0, 1.0]\ndeadline_s = 60\n'
    )
    result = run_scenario(parse_scenario(text))
    far, near = (row.to_dict() for row in result.tasks)
    assert far["constraint"] == "preferred" and near["constraint"] == "critical"
    assert far["status"] == "completed" and far["late"]  # never dropped: finishes late
