"""Each policy on tiny instances with known answers, and the runner's rules."""

from __future__ import annotations

import pytest

from app.arbiter import Arbiter
from app.bench.abbra_policy import ArbiterPolicy
from app.bench.ortools_policy import OrToolsPolicy
from app.bench.policies import EdfPolicy, NearestPolicy, SlackPolicy
from app.bench.sim import Decision, Reading, View, simulate
from app.bench.tsptw import make_policy
from tests.bench.helpers import make, random_instance, trap


def test_nearest_misses_the_far_urgent_task_and_edf_does_not() -> None:
    near = simulate(trap(), NearestPolicy(), "offline")
    assert near.order == [1]
    assert near.dropped == [2]  # dropped once out of reach: the robot never goes there
    assert near.travel == 1.0
    edf = simulate(trap(), EdfPolicy(), "offline")
    assert (edf.order, edf.missed, edf.travel) == ([2, 1], 0, 20.0)
    assert edf.travel_closed == 21.0


def test_least_slack_first_picks_the_smallest_deadline_minus_travel() -> None:
    # A: 1 away, due 4 (slack 3); B: 2 away, due 3 (slack 1); A <-> B 1.
    inst = make([[0, 1, 2], [1, 0, 1], [2, 1, 0]], [(0, 99), (0, 4), (0, 3)])
    res = simulate(inst, SlackPolicy(), "offline")
    assert res.order == [2, 1]
    assert res.missed == 0


def test_paper_auction_goes_near_and_misses_while_plus_sees_it_coming() -> None:
    # eq. 5-7 at t=0: A = (0.9 + exp(-99/100)) / 2 = 0.636 > B = (0 + 1) / 2 = 0.5
    paper = ArbiterPolicy("paper")
    res = simulate(trap(), paper, "offline")
    assert isinstance(paper.arbiter, Arbiter)
    assert (res.order, res.dropped) == ([1], [2])
    plus = simulate(trap(), ArbiterPolicy("plus"), "offline")
    assert (plus.order, plus.missed) == ([2, 1], 0)


def test_abbra_bids_through_the_real_arbiter_with_eq_7() -> None:
    policy = ArbiterPolicy("paper")
    seen: list[dict[str, float]] = []
    step = policy.arbiter.step

    def spy(snapshot: object, now: float):  # type: ignore[no-untyped-def]
        out = step(snapshot, now)
        for bid in out.auctions["drive"].bids:
            seen.append({"level": bid.level, **bid.contributions})
        return out

    policy.arbiter.step = spy  # type: ignore[method-assign]
    simulate(trap(), policy, "offline")
    first = {round(s["level"], 4) for s in seen[:2]}
    assert first == {0.6358, 0.5}
    assert all("distance" in s and "time" in s for s in seen)


def test_unreachable_task_is_dropped_at_once_by_every_policy() -> None:
    inst = make([[0, 5, 1], [5, 0, 5], [1, 5, 0]], [(0, 99), (0, 4), (0, 50)])
    for name in ("abbra", "abbra-plus", "nearest", "edf", "slack"):
        res = simulate(inst, make_policy(name), "offline")
        assert (res.order, res.dropped, res.travel) == ([2], [1], 1.0), name


def test_online_request_mid_segment_turns_the_robot_around() -> None:
    # Task 1 (requested at 0) is 10 away. Task 2 appears at t=2 behind the robot,
    # due at 5: back 2 to the depot, then 1 to node 2; forward would take 8 + 20.
    m = [[0, 10, 1], [10, 0, 20], [1, 20, 0]]
    inst = make(m, [(0, 999), (0, 100), (2, 5)])
    res = simulate(inst, EdfPolicy(), Reading.ONLINE)
    assert res.order == [2, 1]
    assert res.missed == 0
    assert res.travel == 2 + 2 + 1 + 20


def test_online_robot_waits_for_the_next_request() -> None:
    inst = make([[0, 1], [1, 0]], [(0, 99), (10, 20)])
    res = simulate(inst, NearestPolicy(), "online")
    assert (res.order, res.end_t, res.travel) == ([1], 11.0, 1.0)


def test_ortools_plans_the_trap_without_missing() -> None:
    policy = OrToolsPolicy(time_limit_s=0.05)
    res = simulate(trap(), policy, "offline")
    assert (res.order, res.missed) == ([2, 1], 0)
    assert policy.plans == 1
    soft = simulate(trap(), OrToolsPolicy(time_limit_s=0.05, soft=True), "offline")
    assert soft.missed == 0


def test_a_policy_that_chases_a_finished_task_is_ignored() -> None:
    class Stubborn:
        name = "stubborn"
        drops_itself = False

        def decide(self, view: View) -> Decision:
            return Decision(1)

    res = simulate(trap(), Stubborn(), "offline")
    assert res.order == [1]  # after 1 is done it keeps asking for 1; the robot stops


def test_abbra_plus_is_the_plus_rule_on_the_real_arbiter() -> None:
    policy = make_policy("abbra-plus")
    assert isinstance(policy, ArbiterPolicy)
    inst = random_instance(25, seed=3)
    res = simulate(inst, policy, "offline")
    rule = policy.arbiter.mutexes["drive"].rule
    assert rule.name == "plus"
    assert res.order and res.missed == len(res.dropped)


def test_plus_misses_no_more_than_the_paper_on_random_instances() -> None:
    paper = plus = 0
    for seed in range(4):
        inst = random_instance(30, seed=seed, width=30.0)
        paper += simulate(inst, make_policy("abbra"), "offline").missed
        plus += simulate(inst, make_policy("abbra-plus"), "offline").missed
    assert plus < paper


def test_unknown_policy_name_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"policy: unknown policy 'fastest'.*abbra-plus"):
        make_policy("fastest")
