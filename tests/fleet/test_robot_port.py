"""The robot side of orders, on the in-memory robot: an old attempt's revoke must not end
the newer attempt the robot already has (a task that came back to the same robot)."""

from __future__ import annotations

from app.fleet.memrobot import MemoryRobot
from app.fleet.port import LocalEvent
from app.fleet.schemas import Point, TaskOrder

ORDER = TaskOrder(id="t", kind="goto", label="t", target=Point(x=5.0, y=0.0))


async def test_a_revoke_of_an_older_attempt_leaves_the_newer_one() -> None:
    robot = MemoryRobot("r")
    events: list[LocalEvent] = []
    await robot.start(events.append)
    assert await robot.accept(ORDER, 2) is None
    assert await robot.drop("t", 1, "revoke") is False
    assert robot.open["t"].attempt == 2
    assert await robot.drop("t", 2, "cancel") is True
    assert "t" not in robot.open
    assert [(e.attempt, e.kind) for e in events] == [(2, "accepted"), (2, "cancelled")]


async def test_the_same_attempt_twice_is_one_task() -> None:
    robot = MemoryRobot("r")
    events: list[LocalEvent] = []
    await robot.start(events.append)
    assert await robot.accept(ORDER, 1) is None
    assert await robot.accept(ORDER, 1) is None
    assert len(events) == 1 and robot.plan.order() == ["t"]
