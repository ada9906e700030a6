"""The fleet's re-planning between requests (app.fleet.allocation.replan) on hand-built
cases: a re-auction that fixes a miss, the waiting price, and that no move ever makes an
on-time task late or loses a task."""

from __future__ import annotations

import math
import random

import pytest

from app.fleet.allocation import (
    ONLINE,
    Replan,
    RobotPlan,
    Task,
    auction,
    plan_cost,
    predict,
    predicted_misses,
    replan,
)

ORIGIN = (0.0, 0.0)
#: Re-auctions only (no rebalance first), so each case shows the neighbourhood move.
REAUCTION = Replan(exchange=False, iterations=6, eta_weight=0.0)


def held(plans: dict[str, RobotPlan]) -> dict[str, str]:
    return {t: rid for rid, p in plans.items() for t in p.stops}


@pytest.mark.parametrize("near", [None, 0])
def test_a_reauction_makes_room_for_a_task_no_robot_can_insert(near: int | None) -> None:
    # a holds x (far left, due at 6); n (due at 3) only a can reach in time, but not with x
    # in its route either way round; b can take x instead: the re-auction swaps them
    tasks = {"x": Task("x", (-5.0, 0.0), 6.0), "n": Task("n", (2.0, 0.0), 3.0)}
    plans = {
        "a": RobotPlan("a", ORIGIN, 0.0, ("x",)),
        "b": RobotPlan("b", (-8.0, 0.0), 0.0),
        "c": RobotPlan("c", (100.0, 100.0), 0.0),  # far: left out of the bidding with near=0
    }
    assert auction(plans, [tasks["n"]], tasks, 0.0, deep=False).unplaced == ["n"]
    out, still = replan(
        plans, tasks, 0.0, unplaced=["n"], settings=Replan(exchange=False, near=near), seed=3
    )
    assert still == []
    assert held(out) == {"n": "a", "x": "b"}
    assert predicted_misses(out, tasks, 0.0, math.dist) == []


def test_the_waiting_price_keeps_two_robots_serving_at_once() -> None:
    # two tasks side by side at distance 10: one robot drives 11 in all (arrivals 10 and
    # 11), two robots 20.05 (arrivals 10 and 10.05); travel alone packs them on one robot,
    # a high enough waiting price keeps them spread
    tasks = {"p": Task("p", (10.0, 0.0)), "q": Task("q", (10.0, 1.0))}
    spread = {
        "a": RobotPlan("a", ORIGIN, 0.0, ("p",)),
        "b": RobotPlan("b", ORIGIN, 0.0, ("q",)),
    }
    packed, _ = replan(spread, tasks, 0.0, settings=REAUCTION)
    assert sorted(len(p.stops) for p in packed.values()) == [0, 2]
    kept, _ = replan(spread, tasks, 0.0, settings=Replan(exchange=False, eta_weight=20.0))
    assert kept == spread
    one = RobotPlan("a", ORIGIN, 0.0, ("p", "q"))
    assert plan_cost(one, tasks, 0.0) == pytest.approx(11.0)
    assert plan_cost(one, tasks, 0.0, eta_weight=0.5) == pytest.approx(11.0 + 0.5 * 21.0)


def test_a_held_task_gives_way_only_for_two() -> None:
    # a holds x; y and z (both waiting) fit on a only without x, and x fits nowhere else:
    # placing y and z and dropping x is one fewer task waiting, so it is taken
    tasks = {
        "x": Task("x", (-4.0, 0.0), 4.0),
        "y": Task("y", (2.0, 0.0), 2.0),
        "z": Task("z", (3.0, 0.0), 3.0),
    }
    plans = {"a": RobotPlan("a", ORIGIN, 0.0, ("x",))}
    out, still = replan(plans, tasks, 0.0, unplaced=["y", "z"], settings=REAUCTION)
    assert out["a"].stops == ("y", "z") and still == ["x"]
    # one waiting task for one held: nothing changes
    out, still = replan(plans, tasks, 0.0, unplaced=["y"], settings=REAUCTION)
    assert out == plans and still == ["y"]


def random_fleet(seed: int) -> tuple[dict[str, RobotPlan], dict[str, Task], list[str], float]:
    rng = random.Random(seed)
    now = 20.0
    tasks = {
        f"t{i}": Task(
            f"t{i}",
            (rng.uniform(0, 50), rng.uniform(0, 50)),
            now + rng.uniform(10, 120),
            rng.uniform(0, 5),
        )
        for i in range(30)
    }
    plans = {
        f"r{j}": RobotPlan(f"r{j}", (rng.uniform(0, 50), rng.uniform(0, 50)), now + j)
        for j in range(4)
    }
    res = auction(plans, list(tasks.values()), tasks, now, deep=False)
    return res.plans, tasks, res.unplaced, now


@pytest.mark.parametrize("seed", range(6))
def test_replan_never_makes_an_on_time_task_late_nor_loses_one(seed: int) -> None:
    plans, tasks, unplaced, now = random_fleet(seed)
    assert predicted_misses(plans, tasks, now, math.dist) == []
    before = sum(plan_cost(p, tasks, now, eta_weight=ONLINE.eta_weight) for p in plans.values())
    out, still = replan(plans, tasks, now, unplaced=unplaced, seed=seed)
    assert predicted_misses(out, tasks, now, math.dist) == []
    assert len(still) <= len(unplaced)
    assert sorted([*held(out), *still]) == sorted([*held(plans), *unplaced])
    for rid, p in out.items():  # robots keep where and when they are next free
        assert (p.point, p.free_at) == (plans[rid].point, plans[rid].free_at)
        assert all(s.slack >= -1e-6 for s in predict(p, tasks, now).stops)
    # re-auctions alone: as many waiting and no dearer, or fewer waiting
    only = Replan(exchange=False, eta_weight=ONLINE.eta_weight)
    got, left = replan(plans, tasks, now, unplaced=unplaced, settings=only, seed=seed)
    after = sum(plan_cost(p, tasks, now, eta_weight=ONLINE.eta_weight) for p in got.values())
    assert len(left) < len(unplaced) or after <= before + 1e-6
    # iteration-counted and seeded: the same call gives the same plans
    assert replan(plans, tasks, now, unplaced=unplaced, seed=seed) == (out, still)
