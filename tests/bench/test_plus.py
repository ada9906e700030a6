"""ABBRA-plus bidding (app.plus.levels): the look-ahead counts and the mutex hook."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from app.arbiter import Bid, Metric, Mutex
from app.arbiter.auction import auction
from app.plus.levels import (
    KILL_WEIGHT,
    PlusConfig,
    base_levels,
    penalties,
    plus_levels,
)
from app.plus.plan import PlusPlanner, insert, plan_violations, rollout
from app.plus.rule import PlusRule, lookahead_from

# Three goals. From the robot: A 1, B 10, C 4. Deadlines: A 100, B 10, C 30.
TIME_LEFT = np.array([1.0, 10.0, 4.0])
DEADLINE = np.array([100.0, 10.0, 30.0])
BETWEEN = np.array([[0.0, 10.0, 3.0], [10.0, 0.0, 12.0], [3.0, 12.0, 0.0]])


def test_kill_counts_the_tasks_that_serving_a_bid_first_makes_unreachable() -> None:
    parts = penalties(0.0, TIME_LEFT, DEADLINE, BETWEEN, PlusConfig(chain=0))
    # A first: B at 1 + 10 = 11 > 10 (killed), C at 4 <= 30. B first: A 20, C 22 fine.
    # C first: B at 4 + 12 = 16 > 10 (killed).
    assert parts["kill"].tolist() == [1.0, 0.0, 1.0]


def test_chain_counts_misses_of_the_short_deadline_order_look_ahead() -> None:
    parts = penalties(0.0, TIME_LEFT, DEADLINE, BETWEEN, PlusConfig(chain=2))
    # after A: B (11, late) is missed; after B: C at 22 ok then A at 25 ok.
    assert parts["chain"].tolist() == [1.0, 0.0, 1.0]


def test_plus_level_is_the_paper_level_minus_whole_penalties() -> None:
    levels, _ = plus_levels(0.0, TIME_LEFT, DEADLINE, TIME_LEFT, BETWEEN, 0.0)
    base = base_levels(0.0, TIME_LEFT, DEADLINE, TIME_LEFT, 0.0)
    # paper: A (0.9 + e^-0.99) / 2 = 0.636, B (0 + 1) / 2 = 0.5, C (0.6 + e^-0.26) / 2 = 0.686
    assert np.round(base, 3).tolist() == [0.636, 0.5, 0.686]
    assert int(np.argmax(levels)) == 1  # B: the only bid that dooms nobody
    assert levels[0] <= base[0] - KILL_WEIGHT
    assert levels[2] <= base[2] - KILL_WEIGHT


def test_base_level_matches_the_paper_auction() -> None:
    bids = [
        Bid(f"b{i}", [Metric("distance", float(d))], deadline=float(dl), time_left=float(d))
        for i, (d, dl) in enumerate(zip(TIME_LEFT, DEADLINE, strict=True))
    ]
    paper = auction(bids, now=0.0)
    base = base_levels(0.0, TIME_LEFT, DEADLINE, TIME_LEFT, 0.0)
    for i, b in enumerate(bids):
        assert math.isclose(paper.levels[b.behavior], float(base[i]), rel_tol=1e-12)


def test_mutex_with_the_plus_rule_awards_the_bid_that_dooms_nobody() -> None:
    names = ["a", "b", "c"]
    where = {n: i for i, n in enumerate(names)}

    def between(ids: Sequence[str]) -> np.ndarray:
        idx = [where[i] for i in ids]
        return BETWEEN[np.ix_(idx, idx)]

    bids = [
        Bid(n, [Metric("distance", float(d))], deadline=float(dl), time_left=float(d))
        for n, d, dl in zip(names, TIME_LEFT, DEADLINE, strict=True)
    ]
    assert Mutex("drive").award(bids, 0.0).winner == "c"  # eqs. 5-7
    plus = Mutex("drive", rule=PlusRule(lookahead_from(between)))
    result = plus.award(bids, 0.0)
    assert result.winner == "b"
    assert result.contributions["a"]["plus:kill"] == 1.0


def test_bids_without_a_deadline_are_never_doomed_but_can_doom_others() -> None:
    dl = np.array([math.nan, 10.0])
    tl = np.array([1.0, 10.0])
    between = np.array([[0.0, 10.0], [10.0, 0.0]])
    parts = penalties(0.0, tl, dl, between, PlusConfig())
    assert parts["kill"].tolist() == [1.0, 0.0]


def _late_along(now: float, tl: np.ndarray, dl: np.ndarray, m: np.ndarray, seq: list[int]) -> int:
    t, cur, late = now, None, 0
    for j in seq:
        t += tl[j] if cur is None else m[cur, j]
        late += t > dl[j] + 1e-9
        cur = j
    return late


def _random_case(seed: int, n: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 10, size=(n + 1, 2))
    m = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    return m[0, 1:], rng.uniform(5, 40, size=n), m[1:, 1:]


def test_plan_violations_match_serving_each_bid_first_by_hand() -> None:
    for seed in range(20):
        tl, dl, m = _random_case(seed)
        plan = list(np.random.default_rng(seed).permutation(len(tl))[:5])
        got = plan_violations(2.0, tl, dl, m, plan)
        for a in range(len(tl)):
            seq = [a] + [j for j in plan if j != a]
            assert got[a] == _late_along(2.0, tl, dl, m, seq), (seed, a)


def test_insert_finds_the_place_with_fewest_late_arrivals() -> None:
    for seed in range(20):
        tl, dl, m = _random_case(seed)
        plan = [0, 1, 2, 3, 4]
        new_plan, added = insert(0.0, tl, dl, m, plan, 5)
        before = _late_along(0.0, tl, dl, m, plan)
        best = min(
            _late_along(0.0, tl, dl, m, [*plan[:q], 5, *plan[q:]]) for q in range(len(plan) + 1)
        )
        assert added == best - before
        assert _late_along(0.0, tl, dl, m, new_plan) == best


def test_rollout_of_the_trap_serves_the_urgent_task_first() -> None:
    r = rollout(0.0, TIME_LEFT[:2], DEADLINE[:2], BETWEEN[:2, :2], 0.0, PlusConfig())
    assert (r.order, r.missed, r.travel) == ([1, 0], 0, 20.0)


def test_planner_keeps_its_plan_across_rounds_and_moves_the_winner_first() -> None:
    planner = PlusPlanner()
    base = base_levels(0.0, TIME_LEFT, DEADLINE, TIME_LEFT, 0.0)
    keys = ["a", "b", "c"]
    levels, parts = planner.levels(keys, 0.0, base, TIME_LEFT, DEADLINE, BETWEEN, 0.0)
    assert keys[int(np.argmax(levels))] == "b"
    assert planner.plan[0] == "b"
    assert parts["plan"][1] == 0.0
    assert planner.replans == 1
    # next round from b (t = 10): no new bidders, no re-plan
    tl = BETWEEN[1, [0, 2]]
    base = base_levels(10.0, tl, DEADLINE[[0, 2]], tl, 0.0)
    planner.levels(
        ["a", "c"], 10.0, base, tl, DEADLINE[[0, 2]], BETWEEN[np.ix_([0, 2], [0, 2])], 0.0
    )
    assert planner.replans == 1


def test_paper_bids_beside_plus_bids_keep_their_paper_level() -> None:
    names = ["a", "b", "c"]
    where = {n: i for i, n in enumerate(names)}

    def between(ids: Sequence[str]) -> np.ndarray:
        idx = [where[i] for i in ids]
        return BETWEEN[np.ix_(idx, idx)]

    bids = [
        Bid(n, [Metric("distance", float(d))], deadline=float(dl), time_left=float(d))
        for n, d, dl in zip(names, TIME_LEFT, DEADLINE, strict=True)
    ]
    paper = Mutex("drive").award(bids, 0.0)
    mixed = Mutex("drive", rule=PlusRule(lookahead_from(between), applies=lambda b: b != "c"))
    result = mixed.award(bids, 0.0)
    assert result.levels["c"] == paper.levels["c"]  # c bids the paper way, and wins
    assert result.winner == "c"
    assert result.levels["a"] < paper.levels["a"] - 100


def test_standing_bid_and_unreachable_goal_keep_every_level_finite() -> None:
    def between(ids: Sequence[str]) -> np.ndarray:
        m = np.full((len(ids), len(ids)), np.inf)
        np.fill_diagonal(m, 0.0)
        return m

    bids = [
        Bid("avoid", [Metric("distance", 3.0)]),  # no deadline: a standing behavior
        Bid("a", [Metric("distance", 1.0)], deadline=50.0, time_left=1.0),
        Bid("b", [Metric("distance", 2.0)], deadline=60.0, time_left=2.0),
    ]
    paper = Mutex("drive").award(bids, 0.0)
    result = Mutex("drive", rule=PlusRule(lookahead_from(between))).award(bids, 0.0)
    assert all(math.isfinite(v) for v in result.levels.values())
    assert result.levels["avoid"] == paper.levels["avoid"]
    assert "plus:kill" not in result.contributions["avoid"]
    assert result.levels["a"] < paper.levels["a"]  # going to a dooms b (unreachable after)


def test_anytime_planner_spreads_the_rollouts_over_rounds() -> None:
    from tests.bench.helpers import random_instance

    inst = random_instance(12, seed=5)
    keys = list(range(1, 13))
    tl = inst.matrix[0, 1:]
    dl = inst.latest[1:]
    between = inst.matrix[1:, 1:]
    base = base_levels(0.0, tl, dl, tl, 0.0)
    planner = PlusPlanner(rollouts_per_round=1)
    planner.levels(keys, 0.0, base, tl, dl, between, 0.0)
    assert len(planner._todo) == len(planner.portfolio) - 1
    assert set(planner.plan) == set(keys)  # the insertion plan holds every task at once


def test_predict_schedule_rolls_the_robots_own_auction_forward() -> None:
    from app.plus import predict_schedule

    # A is near but late-tolerant, B is far and urgent: the paper goes near first and
    # loses B; plus sees it and serves B first, then A.
    time_left = np.array([1.0, 10.0])
    deadline = np.array([100.0, 10.0])
    between = np.array([[0.0, 10.0], [10.0, 0.0]])
    paper = predict_schedule(0.0, ["a", "b"], time_left, deadline, between)
    assert (paper.order, paper.missed) == (["a"], ["b"])
    assert paper.arrival == {"a": 1.0}
    plus = predict_schedule(0.0, ["a", "b"], time_left, deadline, between, rule="plus")
    assert (plus.order, plus.missed) == (["b", "a"], [])
    assert plus.arrival == {"b": 10.0, "a": 20.0} and plus.travel_s == 20.0
    free = predict_schedule(5.0, ["x"], [3.0], [math.nan], [[0.0]])
    assert free.arrival == {"x": 8.0}  # no deadline: never dropped
    with pytest.raises(ValueError, match="rule"):
        predict_schedule(0.0, ["a"], [1.0], [2.0], [[0.0]], rule="fastest")
