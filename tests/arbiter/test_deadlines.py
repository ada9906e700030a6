"""Time constraints in the step: drop, escalate, preferred, and the "start by" reading.

Every task below is requested at t = 0 with a deadline at t = 10, so eq. 7 has
``D = 10 - 0 = 10`` and the temporal term is ``exp(-(10 - now - time_left) / 10)``.
"""

from __future__ import annotations

import math

import pytest

from app.arbiter import (
    Arbiter,
    Constraint,
    DeadlineReading,
    Goal,
    GoalStatus,
    LatePolicy,
    TimeConstraint,
)
from tests.arbiter.helpers import Probe, kinds, snap


def _arbiter(tc: TimeConstraint) -> tuple[Arbiter, Probe]:
    arb = Arbiter()
    b = Probe("timed")
    arb.add(Goal("t", [b], time=tc, start=0.0))
    arb.add(Goal("other", [Probe("free")]))  # no deadline: keeps the drive busy after a drop
    return arb, b


def _time_term(res: object, behavior: str = "timed") -> float:
    rec = res.auctions["drive"]  # type: ignore[attr-defined]
    return next(r.contributions["time"] for r in rec.bids if r.behavior == behavior)


def test_drop_policy_misses_the_cycle_the_estimate_stops_fitting() -> None:
    arb, b = _arbiter(TimeConstraint(10.0, late_policy=LatePolicy.DROP))
    res = arb.step(snap({"timed": 5.0, "free": 9.0}), now=0.0)
    assert _time_term(res) == pytest.approx(math.exp(-(10 - 0 - 5) / 10))
    assert res.holders["drive"] == ("t", "timed")
    res = arb.step(snap({"timed": 5.0, "free": 9.0}), now=5.0)  # 5 + 5 = 10: still fits
    assert arb.tasks["t"].status is GoalStatus.ACTIVE
    res = arb.step(snap({"timed": 5.5, "free": 9.0}), now=5.0)  # 5 + 5.5 > 10: missed now
    missed = [e for e in res.events if e.kind.value == "missed"]
    assert [e.task for e in missed] == ["t"] and "5.5" in (missed[0].detail or "")
    assert [r.behavior for r in res.auctions["drive"].bids] == ["free"]
    assert res.commands["drive"] == "free@5"
    assert b.log[-1] == ("retired:missed", 5.0)
    assert arb.tasks["t"].status is GoalStatus.MISSED


def test_drop_policy_misses_at_once_a_task_that_cannot_fit_from_the_start() -> None:
    arb, _ = _arbiter(TimeConstraint(10.0))
    res = arb.step(snap({"timed": 30.0, "free": 1.0}), now=0.0)
    assert kinds(res.events)[:2] == ["missed:t", "active:other"]


def test_escalate_policy_keeps_bidding_with_a_temporal_term_above_one() -> None:
    arb, _ = _arbiter(TimeConstraint(10.0, late_policy=LatePolicy.ESCALATE))
    res = arb.step(snap({"timed": 5.0, "free": 9.0}), now=6.0)  # 6 + 5 > 10: late
    assert not [e for e in res.events if e.kind.value == "missed"]
    assert _time_term(res) == pytest.approx(math.exp(-(10 - 6 - 5) / 10))
    assert _time_term(res) > 1.0
    res = arb.step(snap({"timed": 5.0, "free": 9.0}), now=20.0)
    assert _time_term(res) == pytest.approx(math.exp(-(10 - 20 - 5) / 10))  # grows with lateness
    assert res.holders["drive"] == ("t", "timed")


def test_preferred_deadline_never_drops_and_completes_late() -> None:
    arb, _ = _arbiter(TimeConstraint(10.0, constraint=Constraint.PREFERRED))
    res = arb.step(snap({"timed": 50.0, "free": 9.0}), now=0.0)
    assert "missed:t" not in kinds(res.events)
    res = arb.step(snap({"timed": 5.0, "free": 9.0}), now=15.0)
    assert arb.tasks["t"].status is GoalStatus.ACTIVE
    res = arb.step(snap({"free": 9.0}, done=["timed"]), now=20.0)
    assert "completed:t" in kinds(res.events)
    task = arb.tasks["t"]
    assert task.finished_at is not None and task.finished_at > 10.0


def test_start_by_reading_ignores_the_estimate_in_the_temporal_term() -> None:
    arb, _ = _arbiter(TimeConstraint(10.0, reading=DeadlineReading.START))
    res = arb.step(snap({"timed": 5.0, "free": 9.0}, tl={"timed": 500.0}), now=2.0)
    # start by 10: the 500 s estimate neither drops it nor enters eq. 7
    assert _time_term(res) == pytest.approx(math.exp(-(10 - 2) / 10))
    rec = next(r for r in res.auctions["drive"].bids if r.behavior == "timed")
    assert rec.time_left == 500.0  # the record still shows what it offered
    assert arb.tasks["t"].status is GoalStatus.ACTIVE


def test_start_by_reading_misses_a_task_not_started_by_its_deadline() -> None:
    arb = Arbiter()
    arb.add(Goal("t", [Probe("timed")], time=TimeConstraint(10.0, reading=DeadlineReading.START)))
    arb.add(Goal("rival", [Probe("near")]))
    dist = {"timed": 10.0, "near": 0.0}  # rival: level 1; timed: (0 + e^...)/2 < 1
    for now in (0.0, 5.0, 10.0):
        res = arb.step(snap(dist), now=now)
        assert res.holders["drive"] == ("rival", "near")
    res = arb.step(snap(dist), now=10.5)
    missed = [e for e in res.events if e.kind.value == "missed"]
    assert [e.task for e in missed] == ["t"] and "not started by" in (missed[0].detail or "")


def test_start_by_reading_keeps_a_started_task_past_its_deadline() -> None:
    arb = Arbiter()
    arb.add(Goal("t", [Probe("timed")], time=TimeConstraint(10.0, reading=DeadlineReading.START)))
    arb.step(snap({"timed": 3.0}), now=0.0)  # wins: started
    res = arb.step(snap({"timed": 3.0}, tl={"timed": 100.0}), now=12.0)
    assert res.holders["drive"] == ("t", "timed")
    assert arb.tasks["t"].status is GoalStatus.ACTIVE


def test_earliest_start_of_eq7_is_the_request_time_of_the_oldest_timed_task() -> None:
    arb = Arbiter()
    arb.add(Goal("old", [Probe("a")], time=TimeConstraint(100.0)))
    arb.step(snap({"a": 1.0}), now=0.0)
    arb.add(Goal("new", [Probe("b")], time=TimeConstraint(60.0)))
    res = arb.step(snap({"a": 1.0, "b": 1.0}), now=20.0)
    # D = max(100, 60) - min(start 0, start 20) = 100
    assert _time_term(res, "b") == pytest.approx(math.exp(-(60 - 20 - 1) / 100))
    assert _time_term(res, "a") == pytest.approx(math.exp(-(100 - 20 - 1) / 100))


def test_explicit_goal_start_is_used_for_eq7() -> None:
    arb = Arbiter()
    arb.add(Goal("t", [Probe("a")], time=TimeConstraint(50.0), start=-50.0))
    res = arb.step(snap({"a": 0.0}), now=0.0)
    assert _time_term(res, "a") == pytest.approx(math.exp(-(50 - 0 - 0) / 100))


def test_sub_goals_inherit_the_task_deadline() -> None:
    arb = Arbiter()
    pre = Goal("first", [Probe("p", "gripper")])
    arb.add(Goal("t", [Probe("main", prerequisites=[pre])], time=TimeConstraint(10.0)))
    res = arb.step(snap({"p": 2.0, "main": 1.0}), now=0.0)
    rec = res.auctions["gripper"].bids[0]
    assert rec.deadline == 10.0 and rec.contributions["time"] == pytest.approx(math.exp(-0.8))


def test_non_finite_deadline_is_refused() -> None:
    with pytest.raises(ValueError, match="deadline"):
        TimeConstraint(math.inf)


def test_goal_estimate_overrides_the_offered_time_left_for_the_drop_check() -> None:
    arb = Arbiter()
    goal = Goal("t", [Probe("x")], time=TimeConstraint(10.0), start=0.0, estimate=lambda s, n: 50.0)
    arb.add(goal)
    res = arb.step(snap({"x": 1.0}), now=0.0)
    assert kinds(res.events) == ["missed:t"] and goal.last_estimate == 50.0


def test_goal_achieved_predicate_decides_completion() -> None:
    arb = Arbiter()
    arb.add(Goal("t", [Probe("x")], achieved=lambda s, n: n >= 2.0))
    assert arb.step(snap({"x": 1.0}), now=1.0).holders["drive"] == ("t", "x")
    assert kinds(arb.step(snap({"x": 1.0}), now=2.0).events) == ["completed:t"]
