"""The fleet allocation's feasibility logic on hand-built cases (app.fleet.allocation)."""

from __future__ import annotations

import math

import pytest

from app.fleet.allocation import (
    AwardRule,
    Bid,
    RobotPlan,
    Task,
    assign,
    auction,
    award,
    bid,
    lost_robot,
    predict,
    predicted_misses,
    reauction,
    rebalance,
)
from app.fleet.routes import Visit, best_insertion, improve

ORIGIN = (0.0, 0.0)


def robot(rid: str = "a", stops: tuple[str, ...] = (), point=ORIGIN, free_at: float = 0.0):
    return RobotPlan(rid, point, free_at, stops)


def test_predict_gives_arrival_eta_and_slack_with_service_time() -> None:
    tasks = {"x": Task("x", (3.0, 4.0), 10.0, service=2.0), "y": Task("y", (3.0, 0.0), 8.0)}
    s = predict(robot(stops=("x", "y")), tasks, now=1.0)
    assert [st.arrive for st in s.stops] == [6.0, 12.0]  # leaves at now = 1
    assert s.eta() == {"x": 8.0, "y": 12.0}
    assert s.stops[0].slack == 4.0 and s.late == ("y",)
    assert s.travel == 9.0


def test_bid_that_would_make_another_task_miss_is_infeasible() -> None:
    tasks = {"a": Task("a", (10.0, 0.0), 10.0)}
    plan = robot(stops=("a",))
    b_task = Task("b", (0.0, 10.0), 15.0)
    # before a: b on time but a late; after a: b late (10 + 14.1 > 15)
    assert not bid(plan, b_task, tasks, 0.0).feasible
    # the same task with room after a is feasible, after a
    loose = Task("b", (0.0, 10.0), 30.0)
    got = bid(plan, loose, tasks, 0.0)
    assert got.feasible and got.stops == ("a", "b")
    assert got.eta == pytest.approx(10.0 + math.hypot(10, 10))


def test_bid_infeasible_when_its_own_deadline_cannot_be_met() -> None:
    assert not bid(robot(), Task("far", (100.0, 0.0), 50.0), {}, 0.0).feasible
    busy = robot(free_at=60.0, point=(90.0, 0.0))  # still busy until 60
    assert not bid(busy, Task("n", (95.0, 0.0), 64.0), {}, 0.0).feasible
    assert bid(busy, Task("n", (95.0, 0.0), 65.0), {}, 0.0).feasible


def test_marginal_travel_counts_the_return_home() -> None:
    plan = RobotPlan("a", ORIGIN, 0.0, (), home=ORIGIN)
    got = bid(plan, Task("t", (3.0, 4.0)), {}, 0.0)
    assert got.marginal_travel == pytest.approx(10.0) and got.eta == pytest.approx(5.0)


def test_a_late_stop_does_not_block_others_and_is_reported() -> None:
    tasks = {"late": Task("late", (10.0, 0.0), 1.0)}
    plan = robot(stops=("late",))
    assert predicted_misses({"a": plan}, tasks, 0.0, math.dist) == ["late"]
    assert bid(plan, Task("n", (1.0, 0.0), 5.0), tasks, 0.0).feasible


def test_award_takes_the_cheapest_feasible_bid_and_none_without_one() -> None:
    bids = [
        Bid("a", "t", True, eta=5.0, marginal_travel=9.0),
        Bid("b", "t", True, eta=9.0, marginal_travel=4.0),
        Bid("c", "t", False),
    ]
    assert award(bids, AwardRule(), 0.0).robot == "b"
    assert award([Bid("c", "t", False)], AwardRule(), 0.0) is None
    # an eta price can turn it round
    assert award(bids, AwardRule(eta_weight=2.0), 0.0).robot == "a"


def test_risk_price_prefers_the_robot_with_room() -> None:
    tight = Bid("a", "t", True, eta=5.0, marginal_travel=4.0, min_slack=0.5)
    roomy = Bid("b", "t", True, eta=5.0, marginal_travel=5.0, min_slack=50.0)
    assert award([tight, roomy], AwardRule(), 0.0).robot == "a"
    assert award([tight, roomy], AwardRule(risk_weight=1.0, slack_target=10.0), 0.0).robot == "b"


def test_deep_bid_reorders_the_plan_with_abbra_plus_rollouts() -> None:
    tasks = {"A": Task("A", (0.0, 3.0), 100.0), "B": Task("B", (10.0, 0.0), 22.0)}
    plan = robot(stops=("A", "B"))
    c = Task("C", (20.0, 0.0), 21.0)
    assert not bid(plan, c, tasks, 0.0).feasible  # no insertion into A, B keeps both on time
    deep = bid(plan, c, tasks, 0.0, deep=True)
    assert deep.feasible and deep.stops == ("B", "C", "A")
    assert deep.eta == pytest.approx(20.0)


def test_assign_improves_the_route_without_making_a_task_late() -> None:
    pts = {"p": (10.0, 0.0), "q": (20.0, 0.0), "r": (30.0, 0.0)}
    tasks = {k: Task(k, v) for k, v in pts.items()}
    won = Bid("a", "r", True, stops=("q", "p", "r"))
    assert assign(robot(), won, tasks, 0.0).stops == ("p", "q", "r")
    # a deadline on q forbids the shorter order
    tasks["q"] = Task("q", (20.0, 0.0), 20.0)
    tasks["p"] = Task("p", (10.0, 0.0), 100.0)
    kept = assign(robot(), won, tasks, 0.0)
    assert predict(kept, tasks, 0.0).late == ()


def test_auction_spreads_tasks_that_one_robot_cannot_do_alone() -> None:
    tasks = {"e": Task("e", (10.0, 0.0), 11.0), "w": Task("w", (-10.0, 0.0), 11.0)}
    plans = {"a": robot("a"), "b": robot("b")}
    res = auction(plans, list(tasks.values()), tasks, 0.0)
    assert sorted(r for _, r in res.awarded) == ["a", "b"] and res.unplaced == []
    assert predicted_misses(res.plans, tasks, 0.0, math.dist) == []
    # one robot: one of them cannot be placed
    alone = auction({"a": robot("a")}, list(tasks.values()), tasks, 0.0)
    assert len(alone.unplaced) == 1


def test_lost_robot_tasks_go_to_the_others() -> None:
    tasks = {"t1": Task("t1", (5.0, 0.0), 50.0), "t2": Task("t2", (6.0, 0.0), 50.0)}
    plans = {"a": robot("a", ("t1", "t2")), "b": robot("b", point=(4.0, 0.0))}
    res = lost_robot(plans, "a", tasks, 0.0)
    assert "a" not in res.plans and set(res.plans["b"].stops) == {"t1", "t2"}


def test_reauction_moves_a_predicted_miss_to_a_robot_that_makes_it() -> None:
    tasks = {"t": Task("t", (10.0, 0.0), 5.0)}
    plans = {"a": robot("a", ("t",)), "b": robot("b", point=(8.0, 0.0))}
    missing = predicted_misses(plans, tasks, 0.0, math.dist)
    res = reauction(plans, missing, tasks, 0.0)
    assert res.plans["b"].stops == ("t",) and res.plans["a"].stops == ()
    # nobody can make it: it stays with its robot (still predicted late, never lost)
    far = {"t": Task("t", (100.0, 0.0), 5.0)}
    kept = reauction({"a": robot("a", ("t",))}, ["t"], far, 0.0)
    assert kept.plans["a"].stops == ("t",) and kept.unplaced == ["t"]


def test_rebalance_moves_a_task_to_the_robot_beside_it() -> None:
    tasks = {"t": Task("t", (50.0, 0.0), 1000.0)}
    plans = {
        "a": RobotPlan("a", ORIGIN, 0.0, ("t",), home=ORIGIN),
        "b": RobotPlan("b", (50.0, 1.0), 0.0, (), home=(50.0, 1.0)),
    }
    out, moves = rebalance(plans, tasks, 0.0)
    assert moves == 1 and out["b"].stops == ("t",)


def test_routes_insertion_and_improve_directly() -> None:
    seq = [Visit((10.0, 0.0), 10.0)]
    assert best_insertion(ORIGIN, 0.0, seq, Visit((0.0, 10.0), 15.0), math.dist, None) is None
    order = improve(ORIGIN, 0.0, [Visit((2.0, 0.0)), Visit((1.0, 0.0))], math.dist, None)
    assert order == [1, 0]
