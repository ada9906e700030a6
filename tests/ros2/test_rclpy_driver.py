"""The driver alone against a real rclpy node: a namespace and best-effort odometry.

The rclpy robot (``rclpy_robot.py``, ROS 2 Jazzy on Fast DDS) runs under ``/abbra_ns`` and
publishes ``odom`` with the sensor-data profile (best effort), as many bases do; the driver,
in this process, must find it under the same namespace and drive it.
"""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
from pathlib import Path

import pytest

from app.robot.driver import DRIVE, DriveCommand, DriverMode
from app.robot.ros2 import Ros2Config, Ros2Driver
from tests.ros2.conftest import WAIT_S, apoll

pytestmark = pytest.mark.slow
ROBOT = Path(__file__).with_name("rclpy_robot.py")


async def test_a_namespaced_rclpy_robot_with_best_effort_odometry_is_driven(
    domain_id: int, tmp_path: Path
) -> None:
    log = tmp_path / "cmd_vel.jsonl"
    log.touch()
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    robot = subprocess.Popen(
        [sys.executable, str(ROBOT), "--out", str(log), "--max-s", "120",
         "--namespace", "abbra_ns", "--sensor-odom"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    driver = Ros2Driver(Ros2Config(domain_id=domain_id, namespace="abbra_ns"))
    try:
        assert robot.stdout is not None
        ready, _, _ = select.select([robot.stdout], [], [], 60.0)
        assert ready and robot.stdout.readline().strip() == "ready"
        await driver.start()

        async def running() -> bool:
            obs = await driver.read(0.0)
            await driver.write({DRIVE: DriveCommand(0.3, 0.0)}, 0.0)
            return obs.mode is DriverMode.RUNNING and obs.pose.x_m > 0.05

        assert await apoll(running, timeout_s=3 * WAIT_S)  # it moved on our commands
        assert driver.config.topic("odom") == "rt/abbra_ns/odom"
        assert (await driver.read(0.0)).linear_mps > 0.0
        await driver.close()
        cmds = [json.loads(line) for line in log.read_text().splitlines() if line.endswith("}")]
        assert any(c["v"] > 0.0 for c in cmds)
    finally:
        await driver.close()
        if robot.poll() is None:
            assert robot.stdin is not None
            robot.stdin.write("quit\n")
            robot.stdin.flush()
            try:
                robot.wait(timeout=10)
            except subprocess.TimeoutExpired:
                robot.kill()
                robot.wait(timeout=10)
