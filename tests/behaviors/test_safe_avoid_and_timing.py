"""Safe-avoid bids only near obstacles; new tasks bid next cycle; infeasible critical drop."""

from __future__ import annotations

import math

from app.arbiter import Arbiter, GoalStatus, LatePolicy
from app.behaviors import Library, SafeAvoid
from app.robot.driver import Observation, Pose, RangeScan
from app.tasks import TaskKind
from tests.behaviors.helpers import open_world, spec


def scan(front_m: float) -> RangeScan:
    angles = tuple(-math.pi + (i + 0.5) * math.pi / 12 for i in range(24))
    ranges = tuple(front_m if abs(a) < 0.3 else 5.0 for a in angles)
    return RangeScan(angles_rad=angles, ranges_m=ranges, max_range_m=5.0)


def at(t: float, front_m: float = 5.0) -> Observation:
    return Observation(t_s=t, pose=Pose(2.0, 2.0, 0.0), ranges=scan(front_m))


def test_safe_avoid_is_silent_when_clear_and_takes_the_drive_when_close() -> None:
    lib = Library(open_world(), map_known=False)
    (standing,) = lib.standing_goals()
    ((_, avoid),) = list(standing.leaves())
    assert isinstance(avoid, SafeAvoid)
    assert avoid.offer(lib.snapshot(at(0.0), 0.0), 0.0) is None
    arb = Arbiter()
    arb.add(standing)
    arb.add(lib.build_goal(spec("a", target=(8.0, 2.0))))
    res = arb.step(lib.snapshot(at(0.0, front_m=0.3), 0.0), 0.0)
    assert res.holders["drive"] == ("safe-avoid", "safe-avoid")
    assert res.commands["drive"].linear_mps <= 0.0
    res = arb.step(lib.snapshot(at(0.1, front_m=3.0), 0.1), 0.1)
    assert res.holders["drive"] == ("a", "a:goto")


def test_a_task_added_between_cycles_bids_on_the_very_next_cycle() -> None:
    lib = Library(open_world(), map_known=True)
    arb = Arbiter()
    arb.add(lib.build_goal(spec("far", target=(8.0, 12.0))))
    first = arb.step(lib.snapshot(at(0.0), 0.0), 0.0)
    assert [b.task for b in first.auctions["drive"].bids] == ["far"]
    arb.add(lib.build_goal(spec("near", target=(4.0, 2.0), t=0.05)))
    second = arb.step(lib.snapshot(at(0.1), 0.1), 0.1)
    assert {b.task for b in second.auctions["drive"].bids} == {"far", "near"}
    assert second.holders["drive"] == ("near", "near:goto")


def test_infeasible_critical_deadline_is_missed_at_once_under_drop() -> None:
    lib = Library(open_world(), map_known=True, late_policy="drop")
    arb = Arbiter()
    arb.add(lib.build_goal(spec("late", target=(8.0, 12.0), deadline_t=5.0)))
    arb.add(lib.build_goal(spec("ok", target=(4.0, 2.0))))
    res = arb.step(lib.snapshot(at(0.0), 0.0), 0.0)
    assert arb.tasks["late"].status is GoalStatus.MISSED
    assert any(e.kind.value == "missed" and e.task == "late" for e in res.events)
    assert res.holders["drive"] == ("ok", "ok:goto")


def test_infeasible_critical_deadline_keeps_bidding_under_escalate() -> None:
    lib = Library(open_world(), map_known=True)
    arb = Arbiter()
    escalate = LatePolicy.ESCALATE  # the task's own policy
    arb.add(lib.build_goal(spec("late", target=(8.0, 12.0), deadline_t=5.0, late_policy=escalate)))
    arb.add(lib.build_goal(spec("ok", target=(4.0, 2.0))))
    res = arb.step(lib.snapshot(at(0.0), 0.0), 0.0)
    assert arb.tasks["late"].status is GoalStatus.ACTIVE
    late_bid = next(b for b in res.auctions["drive"].bids if b.task == "late")
    assert late_bid.contributions["time"] > 1.0
    assert res.holders["drive"] == ("late", "late:goto")


def test_tight_feasible_deadline_beats_a_nearer_goal() -> None:
    lib = Library(open_world(), map_known=False)
    arb = Arbiter()
    # far goal 10 m away needs 10 s; 11 s deadline: tight but feasible
    arb.add(lib.build_goal(spec("tight", target=(2.0, 12.0), deadline_t=11.0)))
    arb.add(lib.build_goal(spec("near", target=(6.0, 2.0))))
    arb.add(lib.build_goal(spec("farthest", target=(18.0, 14.0))))
    res = arb.step(lib.snapshot(at(0.0), 0.0), 0.0)
    assert res.holders["drive"] == ("tight", "tight:goto")
    assert lib.resources_for(TaskKind.GOTO) == frozenset({"drive"})
