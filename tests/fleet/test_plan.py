"""An agent's plan and the fleet's choice among quotes, on hand-built cases (robot seconds)."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

from app.fleet.allocation import ONLINE, Task
from app.fleet.auction import RULE, winner
from app.fleet.plan import AgentPlan
from app.fleet.schemas import BidReply

NOW = datetime(2026, 1, 1, tzinfo=UTC)


def plan() -> AgentPlan:
    return AgentPlan("r", math.dist)


def test_an_idle_robot_quotes_the_straight_line() -> None:
    q = plan().quote(Task("a", (3.0, 4.0)), (0.0, 0.0), 10.0)
    assert q.feasible and q.eta_t == 15.0 and q.marginal_s == 5.0 and q.busy_s == 0.0


def test_a_task_on_the_way_goes_first_and_the_etas_follow_the_plan() -> None:
    p = plan()
    p.add("far", Task("far", (10.0, 0.0)), (0.0, 0.0), 0.0)
    p.add("near", Task("near", (4.0, 0.0)), (0.0, 0.0), 0.0)
    assert p.order() == ["near", "far"]
    assert p.etas((0.0, 0.0), 0.0) == {"near": 4.0, "far": 10.0}


def test_the_active_task_stays_first_and_the_robot_is_free_at_its_end() -> None:
    p = plan()
    p.add("far", Task("far", (10.0, 0.0)), (0.0, 0.0), 0.0)
    p.active = "far"
    p.add("near", Task("near", (4.0, 0.0)), (0.0, 0.0), 0.0)
    assert p.order() == ["far", "near"]
    assert p.etas((0.0, 0.0), 0.0) == {"far": 10.0, "near": 16.0}


def test_a_quote_that_would_make_a_planned_task_miss_is_infeasible_with_its_tail_eta() -> None:
    p = plan()
    p.add("due", Task("due", (5.0, 0.0), deadline=5.0), (0.0, 0.0), 0.0)
    q = p.quote(Task("new", (0.0, 5.0), deadline=6.0), (0.0, 0.0), 0.0)
    assert not q.feasible
    assert q.eta_t is not None and math.isclose(q.eta_t, 5.0 + math.hypot(5.0, 5.0))


def test_a_task_without_a_known_place_is_planned_last_without_an_eta() -> None:
    p = plan()
    p.add("find", None, (0.0, 0.0), 0.0)
    p.add("a", Task("a", (1.0, 0.0)), (0.0, 0.0), 0.0)
    assert p.order() == ["a", "find"]
    assert "find" not in p.etas((0.0, 0.0), 0.0)
    p.remove("find")
    assert p.order() == ["a"]


def reply(
    robot: str, *, feasible: bool = True, eta_s: float, marginal: float | None = 1.0
) -> BidReply:
    return BidReply(
        round="x", robot_id=robot, ok=True, feasible=feasible,
        eta_at=NOW + timedelta(seconds=eta_s), marginal_s=marginal,
    )  # fmt: skip


def test_the_award_takes_the_least_added_travel_among_feasible_bids() -> None:
    got = winner([reply("a", eta_s=3, marginal=9.0), reply("b", eta_s=8, marginal=2.0)], NOW)
    assert got is not None and got.robot_id == "b"


def test_the_award_prices_waiting_as_the_online_benchmark_does() -> None:
    # b adds 0.5 s less travel but finishes 9 s later: 0.2 s per second of waiting
    got = winner([reply("a", eta_s=1, marginal=2.0), reply("b", eta_s=10, marginal=1.5)], NOW)
    assert got is not None and got.robot_id == "a"
    assert ONLINE.rule == RULE


def test_a_feasible_bid_beats_any_infeasible_one() -> None:
    got = winner([reply("a", feasible=False, eta_s=1), reply("b", eta_s=50, marginal=40.0)], NOW)
    assert got is not None and got.robot_id == "b"


def test_with_no_feasible_bid_the_least_late_robot_gets_it() -> None:
    bids = [reply("a", feasible=False, eta_s=30), reply("b", feasible=False, eta_s=20)]
    got = winner(bids, NOW)
    assert got is not None and got.robot_id == "b"


def test_robots_that_cannot_do_it_never_win() -> None:
    refuse = BidReply(round="x", robot_id="a", ok=False, reason="kind: no camera", field="kind")
    assert winner([refuse], NOW) is None
