"""A fleet robot's e-stop is a latch too (issue 16): the agent's :class:`LocalRobot` runs the
same control loop on its own store, so an e-stop engaged before the agent stops holds when
it starts again, with a task waiting, until an explicit release; then the robot drives.

Real robot thread and real time (the loop's 20 Hz): every wait polls with a bounded deadline.
"""

from __future__ import annotations

from pathlib import Path

from app.fleet.local import LocalRobot
from app.fleet.schemas import Point, TaskOrder
from app.robot.driver import STOP, FakeDriver
from tests.service.conftest import make_settings
from tests.service.test_loop_thread import moving, until

ORDER = TaskOrder(id="t", kind="goto", label="far", target=Point(x=10.0, y=7.0))


def driver_of(robot: LocalRobot) -> FakeDriver:
    assert robot.rt is not None
    driver = robot.rt.driver
    assert isinstance(driver, FakeDriver)
    return driver


async def test_a_fleet_robots_estop_survives_an_agent_restart(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, start_pose=(2.0, 2.0, 0.0))
    robot = LocalRobot(settings)
    await robot.start(lambda ev: None)
    try:
        assert await robot.accept(ORDER, 1) is None
        await until(lambda: moving(driver_of(robot).writes[-1].get("drive")))
        await robot.estop()
        assert robot.rt is not None and robot.rt.mode == "estopped"
    finally:
        await robot.close()

    again = LocalRobot(settings)
    await again.start(lambda ev: None)
    try:
        rt = again.rt
        assert rt is not None and rt.mode == "estopped"
        driver = driver_of(again)
        cycles = rt.cycles
        await until(lambda: rt.cycles >= cycles + 10)
        assert driver.writes and all(w["drive"] == STOP for w in driver.writes)
        await until(lambda: again.status().mode == "estopped")
        assert [p.id for p in again.status().plan] == ["t"]  # the task waits, not lost
        await again.release()
        await until(lambda: moving(driver.writes[-1].get("drive")))
        assert rt.mode == "running"
    finally:
        await again.close()
