"""What the behavior library gives plus bidding: goal locations, travel times, the rule."""

from __future__ import annotations

import numpy as np

from app.arbiter import Arbiter
from app.arbiter.column_auction import BidArrays, auction_levels
from app.behaviors import Library
from app.plus import PlusRule
from app.robot.driver import Observation, Pose
from app.robot.world import World, WorldObject
from app.tasks import TaskKind, TaskSpec

WALLED = World.build(
    (20.0, 15.0),
    [[10.0, 0.0, 10.0, 9.0]],
    [WorldObject("green", "green", (16.0, 12.0))],
)


def spec(tid: str, kind: TaskKind = TaskKind.GOTO, **kw: object) -> TaskSpec:
    return TaskSpec(id=tid, kind=kind, label=tid, requested_t=0.0, **kw)  # type: ignore[arg-type]


def snap_at(lib: Library, x: float, y: float) -> None:
    lib.snapshot(Observation(t_s=0.0, pose=Pose(x, y, 0.0)), 0.0)


def test_travel_goes_round_the_wall_with_the_map_and_straight_without() -> None:
    a, b = (8.0, 3.0), (12.0, 3.0)
    mapped = Library(WALLED, map_known=True, max_speed_mps=0.5)
    blind = Library(WALLED, map_known=False, max_speed_mps=0.5)
    assert blind.travel_s(a, b) == 4.0 / 0.5
    around = mapped.travel_s(a, b)
    assert around > 2 * 6.0 / 0.5  # up past the wall's end at y = 9 and down again
    assert abs(mapped.travel_s(b, a) - around) < 1.0
    m = mapped.travel_matrix([a, b, (2.0, 3.0)])
    assert m.shape == (3, 3) and np.all(np.diag(m) == 0.0)
    assert m[0, 2] == 6.0 / 0.5  # in plain sight: the straight line


def test_drive_goal_knows_goto_targets_and_not_unseen_searches() -> None:
    lib = Library(WALLED, map_known=True)
    arbiter = Arbiter(("drive", "camera", "gripper"))
    arbiter.add(lib.build_goal(spec("g", target=(4.0, 6.0), bidding="plus")))
    arbiter.add(lib.build_goal(spec("f", TaskKind.FIND, object="green")))
    snap_at(lib, 1.0, 2.0)
    assert lib.drive_goal("g:goto") == (4.0, 6.0)
    assert lib.drive_goal("f:seek") is None  # not seen yet: no place to plan with
    assert lib.drive_goal("safe-avoid") is None
    assert lib.bids_plus("g:goto") and not lib.bids_plus("f:seek")


def test_rule_leaves_a_round_without_plus_bids_exactly_as_the_paper_has_it() -> None:
    lib = Library(WALLED, map_known=True)
    arbiter = Arbiter(("drive", "camera", "gripper"))
    for i, (x, y) in enumerate([(4.0, 6.0), (15.0, 3.0)]):
        arbiter.add(lib.build_goal(spec(f"p{i}", target=(x, y), deadline_t=60.0 + i)))
    rule = lib.install_plus(arbiter)
    assert isinstance(rule, PlusRule)
    assert arbiter.mutexes["drive"].rule is rule
    assert lib.install_plus(arbiter) is rule  # once
    snap_at(lib, 1.0, 2.0)
    arrays = BidArrays(
        behaviors=["p0:goto", "p1:goto"],
        values={"distance": np.array([5.0, 14.0])},
        higher={"distance": False},
        deadline=np.array([60.0, 61.0]),
        time_left=np.array([10.0, 28.0]),
        start=np.array([0.0, 0.0]),
    )
    levels, parts = rule(arrays, 0.0)
    paper, paper_parts = auction_levels(arrays, 0.0)
    assert np.array_equal(levels, paper)
    assert parts.keys() == paper_parts.keys()


def test_plus_bid_that_would_doom_another_deadline_ranks_below_the_one_that_does_not() -> None:
    lib = Library(World.build((30.0, 30.0)), map_known=False)
    arbiter = Arbiter(("drive", "camera", "gripper"))
    # east due at 32 s; a near goal north first would leave too little time for east + west
    arbiter.add(lib.build_goal(spec("east", target=(25.0, 15.0), deadline_t=32.0, bidding="plus")))
    arbiter.add(lib.build_goal(spec("west", target=(5.0, 15.0), deadline_t=39.0, bidding="plus")))
    arbiter.add(lib.build_goal(spec("near", target=(15.0, 19.0), bidding="plus")))
    rule = lib.install_plus(arbiter)
    assert rule is not None
    snap_at(lib, 15.0, 15.0)
    arrays = BidArrays(
        behaviors=["east:goto", "west:goto", "near:goto"],
        values={"distance": np.array([10.0, 10.0, 4.0])},
        higher={"distance": False},
        deadline=np.array([32.0, 39.0, np.nan]),
        time_left=np.array([20.0, 20.0, 8.0]),
        start=np.array([0.0, 0.0, 0.0]),
    )
    paper, _ = auction_levels(arrays, 0.0)
    assert int(np.argmax(paper)) == 2  # nearest first
    levels, parts = rule(arrays, 0.0)
    assert int(np.argmax(levels)) == 0
    assert "plus:plan" in parts and parts["plus:plan"][2] >= 1.0
