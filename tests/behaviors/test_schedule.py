"""A robot predicts its own schedule by rolling its auction forward over its open tasks."""

from __future__ import annotations

import pytest

from app.arbiter import Arbiter
from app.behaviors import Library
from app.behaviors.schedule import robot_schedule
from app.robot.driver import Observation, Pose
from app.robot.world import World
from tests.behaviors.helpers import spec


def _robot(bidding: str) -> tuple[Library, Arbiter]:
    lib = Library(World.build((30.0, 30.0)), map_known=False)
    arb = Arbiter()
    # the near goal first would leave too little time for east and then west
    arb.add(lib.build_goal(spec("east", target=(25.0, 15.0), deadline_t=32.0, bidding=bidding)))
    arb.add(lib.build_goal(spec("west", target=(5.0, 15.0), deadline_t=34.0, bidding=bidding)))
    arb.add(lib.build_goal(spec("near", target=(15.0, 19.0), bidding=bidding)))
    if bidding == "plus":
        lib.install_plus(arb)
    return lib, arb


def test_the_paper_robot_predicts_it_goes_near_first_and_loses_a_deadline() -> None:
    lib, arb = _robot("paper")
    snap = lib.snapshot(Observation(t_s=0.0, pose=Pose(15.0, 15.0, 0.0)), 0.0)
    arb.step(snap, 0.0)
    plan = robot_schedule(lib, arb, snap, 0.0)
    assert plan.order[0] == "near"
    assert plan.arrival["near"] == pytest.approx(4.0)
    assert plan.missed  # one of the deadlines is lost
    assert set(plan.order) | set(plan.missed) == {"east", "west", "near"}


def test_the_plus_robot_predicts_it_meets_both_deadlines() -> None:
    lib, arb = _robot("plus")
    snap = lib.snapshot(Observation(t_s=0.0, pose=Pose(15.0, 15.0, 0.0)), 0.0)
    arb.step(snap, 0.0)
    plan = robot_schedule(lib, arb, snap, 0.0)
    assert plan.order[0] == "east" and plan.missed == []
    assert sorted(plan.order) == ["east", "near", "west"]
    assert plan.arrival["east"] == pytest.approx(10.0)
    assert plan.arrival["west"] <= 34.0  # near on the way costs west nothing it needs
