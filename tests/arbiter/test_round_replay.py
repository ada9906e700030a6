"""A recorded round, decided again from its plain-JSON input, gives the identical outcome."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from app.arbiter import (
    Arbiter,
    Bid,
    Goal,
    Metric,
    Mutex,
    Offer,
    RoundInput,
    TimeConstraint,
    auction,
    redecide,
)
from app.arbiter.bid_table import table_of_bids
from app.behaviors.functions import FunctionBehavior
from app.bench.abbra_policy import ArbiterPolicy
from app.bench.sim import simulate
from app.recording.round_json import round_from_json, round_to_json
from tests.arbiter.test_column_auction import bid_sets, times
from tests.bench.helpers import random_instance


def _replayed(record_input: RoundInput) -> RoundInput:
    text = json.dumps(round_to_json(record_input), allow_nan=False)  # plain JSON, no NaN/inf
    return round_from_json(json.loads(text))


def _same(a: RoundInput, live_winner: str | None, live_levels: np.ndarray) -> None:
    again = redecide(_replayed(a))
    assert again.winner == live_winner
    assert again.levels.tolist() == live_levels.tolist()  # to the bit


def test_every_round_of_a_step_carries_its_input_and_outcome() -> None:
    arb = Arbiter(resources=("drive", "camera"))

    def near(d: float):  # type: ignore[no-untyped-def]
        return lambda s, t: Offer([Metric("distance", d), Metric("distance", d / 2)], 3.0)

    arb.add(Goal("a", [FunctionBehavior("a:go", "drive", near(4.0))], time=TimeConstraint(50.0)))
    arb.add(Goal("b", [FunctionBehavior("b:go", "drive", near(2.0))], start=1.0))
    res = arb.step(None, 5.0)
    rec = res.auctions["drive"]
    assert rec.input is not None and rec.outcome is not None
    data = round_to_json(rec.input)
    assert (data["now"], data["resource"], data["rule"], data["incumbent"]) == (
        5.0, "drive", "paper", None,
    )  # fmt: skip
    assert [b["task"] for b in data["bids"]] == ["a", "b"]
    assert data["bids"][0]["deadline"] == 50.0 and data["bids"][0]["time_left"] == 3.0
    assert [m["kind"] for m in data["bids"][1]["metrics"]] == ["distance", "distance"]
    assert rec.outcome.winner == rec.winner == "b:go"
    assert res.auctions["camera"].input is None  # nobody bid
    _same(rec.input, rec.winner, rec.outcome.levels)
    res = arb.step(None, 6.0)
    assert res.auctions["drive"].input.incumbent == "b:go"  # type: ignore[union-attr]


@settings(
    max_examples=150,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(bids=bid_sets(min_size=1), now=times)
def test_production_rounds_agree_with_the_specification_and_replay_exactly(
    bids: list[Bid], now: float
) -> None:
    incumbent = bids[-1].behavior
    round_input, outcome = Mutex("drive").decide(table_of_bids(bids), now, incumbent)
    ref = auction(bids, now, incumbent=incumbent)
    for i, b in enumerate(bids):
        assert math.isclose(outcome.levels[i], ref.levels[b.behavior], rel_tol=1e-9, abs_tol=1e-9)
        assert outcome.contributions(i).keys() == ref.contributions[b.behavior].keys()
    _same(round_input, outcome.winner, outcome.levels)


@pytest.mark.parametrize("bidding", ["paper", "plus"])
def test_tsptw_rounds_replay_with_their_rule_and_plan(bidding: str) -> None:
    policy = ArbiterPolicy(bidding)
    inputs: list[tuple[RoundInput, str | None, np.ndarray]] = []
    step = policy.arbiter.step

    def spy(snapshot: object, now: float):  # type: ignore[no-untyped-def]
        out = step(snapshot, now)
        rec = out.auctions["drive"]
        if rec.input is not None and rec.outcome is not None:
            inputs.append((rec.input, rec.winner, rec.outcome.levels))
        return out

    policy.arbiter.step = spy  # type: ignore[method-assign]
    simulate(random_instance(12, seed=5), policy, "offline")
    assert len(inputs) > 5
    for round_input, winner, levels in inputs:
        assert round_input.rule == bidding
        if bidding == "plus":
            assert round_to_json(round_input)["params"]["plan"] is not None
        _same(round_input, winner, levels)


def test_an_unknown_rule_is_refused_by_name() -> None:
    round_input = Mutex("drive").decide(table_of_bids([Bid("a", [Metric("d", 1.0)])]), 0.0)[0]
    data = round_to_json(round_input) | {"rule": "fastest"}
    with pytest.raises(ValueError, match="'fastest'"):
        redecide(round_from_json(data))


def test_a_column_no_bid_carries_does_not_cost_the_recorded_order() -> None:
    """A bidder group's column can be absent from every row (all NaN): the replay rebuilds
    no such column from the bids, and must still sum the others in the live order."""
    from app.arbiter.column_auction import BidArrays

    rng = np.random.default_rng(3)
    for _ in range(200):
        values = {"distance": np.full(3, np.nan)}
        for column in ("b", "a", "c"):  # not the order the rows first carry them in
            values[column] = rng.uniform(0.1, 50.0, 3)
        values["b"][0] = np.nan
        arrays = BidArrays(
            ["x", "y", "z"],
            values,
            dict.fromkeys(values, False),
            np.full(3, np.nan),
            np.zeros(3),
            np.full(3, np.nan),
        )
        live = RoundInput(1.0, "drive", None, "paper", {}, arrays, ["t1", "t2", "t3"])
        outcome = redecide(live)
        _same(live, outcome.winner, outcome.levels)
