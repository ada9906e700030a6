"""goto: one distance metric, nearest first, done on arrival, follows the planned path."""

from __future__ import annotations

import math

import pytest

from app.arbiter import Arbiter, GoalStatus, StepResult
from app.behaviors import Library
from app.behaviors.drive import TIME_RESERVE
from app.tasks import TaskKind
from tests.behaviors.helpers import fake, open_world, run, spec


@pytest.mark.parametrize("map_known", [True, False])
def test_goto_bids_one_distance_metric_and_time_from_path_over_speed(map_known: bool) -> None:
    lib = Library(open_world(), map_known=map_known, max_speed_mps=0.5)
    goal = lib.build_goal(spec("a", target=(6.0, 2.0)))
    drv = fake()
    import asyncio

    obs = asyncio.run(drv.read(0.0))
    snap = lib.snapshot(obs, 0.0)
    ((_, b),) = list(goal.leaves())
    offer = b.offer(snap, 0.0)
    assert offer is not None
    assert [m.kind for m in offer.metrics] == ["distance"]
    assert offer.metrics[0].value == pytest.approx(4.0, abs=0.15)
    plain = offer.metrics[0].value / 0.5
    # it bids its plain estimate plus the reserve; the estimate (and the drop policy) is plain
    assert offer.time_left == pytest.approx((1.0 + TIME_RESERVE) * plain)
    assert lib.estimate(spec("a", target=(6.0, 2.0)), snap) == pytest.approx(plain)


def test_nearest_goal_first_then_the_other() -> None:
    lib = Library(open_world(), map_known=True)
    arb = Arbiter()
    for g in lib.standing_goals():
        arb.add(g)
    arb.add(lib.build_goal(spec("far", target=(8.0, 12.0))))
    arb.add(lib.build_goal(spec("near", target=(5.0, 3.0))))
    done: list[str] = []

    def watch(now: float, res: StepResult) -> None:
        done.extend(e.task for e in res.events if e.kind.value == "completed")

    end = run(lib, arb, fake(), 120.0, watch)
    assert done == ["near", "far"], (done, end)


def test_true_path_goes_around_the_wall_when_the_map_is_known() -> None:
    lib = Library(open_world(), map_known=True)
    arb = Arbiter()
    arb.add(lib.build_goal(spec("across", target=(14.0, 2.0))))
    import asyncio

    drv = fake()
    snap = lib.snapshot(asyncio.run(drv.read(0.0)), 0.0)
    assert snap.distance_to((14.0, 2.0)) > 16.0  # around the wall's end at y = 9
    path = lib.path_for("across", snap)
    assert path is not None and max(y for _, y in path) > 9.0
    ys: list[float] = []
    run(lib, arb, drv, 200.0, lambda now, res: ys.append(drv._pose.y_m))
    assert arb.tasks["across"].status is GoalStatus.COMPLETED
    assert max(ys) > 9.0


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"target": (30.0, 2.0)}, "target: (30, 2) is outside the world"),
        ({"target": (10.0, 4.0)}, "target: (10, 4) is inside a wall"),
    ],
)
def test_validate_names_the_field(kw: dict[str, object], field: str) -> None:
    lib = Library(open_world(), map_known=True)
    with pytest.raises(ValueError, match=r"^" + field.replace("(", r"\(").replace(")", r"\)")):
        lib.validate(spec("x", **kw))


def test_validate_unknown_object_and_missing_resource() -> None:
    lib = Library(open_world(), map_known=False, resources=("drive",))
    with pytest.raises(ValueError, match=r"^object: no object named 'nope'"):
        lib.validate(spec("x", TaskKind.VISIT, object="nope"))
    with pytest.raises(ValueError, match=r"^kind: 'find' needs camera"):
        lib.validate(spec("x", TaskKind.FIND, object="nope"))
    assert lib.resources_for(TaskKind.FIND) == frozenset({"drive", "camera"})
    assert math.isfinite(lib.max_speed_mps)


@pytest.mark.parametrize(("policy", "status"), [("escalate", "active"), ("drop", "missed")])
def test_a_tasks_own_late_policy_decides_when_its_deadline_is_impossible(
    policy: str, status: str
) -> None:
    from app.arbiter import LatePolicy

    lib = Library(open_world(), map_known=True, late_policy="drop")  # the server's default
    arb = Arbiter()
    arb.add(
        lib.build_goal(
            spec("far", target=(18.0, 13.0), deadline_t=2.0, late_policy=LatePolicy(policy))
        )
    )
    drv = fake()
    import asyncio

    obs = asyncio.run(drv.read(0.0))
    arb.step(lib.snapshot(obs, 0.0), 0.0)
    assert arb.tasks["far"].status.value == status
