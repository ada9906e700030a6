"""End to end against real ROS 2: ``abbra serve --driver ros2`` drives an rclpy robot.

Two processes on loopback: the rclpy robot (``rclpy_robot.py``: ROS 2 Jazzy on Fast DDS,
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) that integrates ``cmd_vel`` into ``odom``,
publishes a map on ``map`` and logs every ``cmd_vel`` it receives; and the service itself,
started as a user would. The tests talk HTTP to the service and read the robot's log.
Real time is inherent (discovery, a 20 Hz loop): every wait polls with a deadline.
"""

from __future__ import annotations

import json
import math
import os
import select
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import httpx
import pytest

pytestmark = pytest.mark.slow

T = TypeVar("T")
ROBOT = Path(__file__).with_name("rclpy_robot.py")


@dataclass
class Rig:
    robot: subprocess.Popen[str]
    service: subprocess.Popen[bytes]
    http: httpx.Client
    log: Path

    def cmds(self) -> list[dict[str, float]]:
        out = []
        for line in self.log.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:  # a line being written
                break
        return out

    def robot_state(self) -> dict[str, Any]:
        r = self.http.get("/api/v1/robot")
        assert r.status_code == 200, r.text
        body: dict[str, Any] = r.json()
        return body

    def tell(self, word: str) -> None:
        assert self.robot.stdin is not None
        self.robot.stdin.write(word + "\n")
        self.robot.stdin.flush()


def until(check: Callable[[], T | None], what: str, timeout_s: float = 30.0) -> T:
    deadline = time.monotonic() + timeout_s
    while True:
        value = check()
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    from tests.ros2.conftest import _IDS

    domain = 1 + next(_IDS) % 231
    tmp = tmp_path_factory.mktemp("ros2-e2e")
    log = tmp / "cmd_vel.jsonl"
    log.touch()
    env = {
        **os.environ,
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    robot = subprocess.Popen(
        [sys.executable, str(ROBOT), "--out", str(log), "--max-s", "300"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert robot.stdout is not None
    ready, _, _ = select.select([robot.stdout], [], [], 60.0)
    assert ready and robot.stdout.readline().strip() == "ready", "the rclpy robot did not start"
    port = free_port()
    service = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--driver", "ros2", "--db", ":memory:",
         "--port", str(port), "--ros-domain-id", str(domain), "--log-level", "warning"],
        env={k: v for k, v in env.items() if k != "ROS_DOMAIN_ID"},  # the option decides
        stdout=subprocess.DEVNULL,
        stderr=open(tmp / "service.log", "wb"),  # noqa: SIM115 - the child owns it
    )  # fmt: skip
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=5.0) as http:
            rig = Rig(robot, service, http, log)

            def up() -> bool:
                try:
                    state = rig.robot_state()
                except httpx.TransportError:
                    return False
                return state["mode"] == "running" and state["driver"]["map_version"] == 1

            until(up, "the service to see the rclpy robot's odometry and map", 90.0)
            yield rig
    finally:
        stop(service)
        rig_robot_quit(robot)


def rig_robot_quit(robot: subprocess.Popen[str]) -> None:
    if robot.poll() is None and robot.stdin is not None:
        try:
            robot.stdin.write("quit\n")
            robot.stdin.flush()
            robot.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            pass
    stop(robot)


def post_goto(rig: Rig, x: float, y: float) -> dict[str, Any]:
    r = rig.http.post("/api/v1/tasks", json={"kind": "goto", "target": {"x": x, "y": y}})
    assert r.status_code == 201, r.text
    body: dict[str, Any] = r.json()
    return body


def test_a_goto_around_the_robots_mapped_wall_completes(rig: Rig) -> None:
    # the rclpy map has a wall at x = 5 from the floor up to y = 4: the way is around it
    shown = rig.http.get("/api/v1/map").json()
    assert shown["size"] == pytest.approx([12.0, 8.0])
    assert any(w == pytest.approx([5.0, 4.0, 5.1, 4.0]) for w in shown["walls"])  # its top
    r = rig.http.post("/api/v1/tasks", json={"kind": "goto", "target": {"x": 5.0, "y": 2.0}})
    assert r.status_code == 422 and "occupied cell of the map" in r.text
    task = post_goto(rig, 2.5, 1.0)
    assert task["estimate"]["feasible"] is True

    def finished() -> dict[str, Any] | None:
        body: dict[str, Any] = rig.http.get(f"/api/v1/tasks/{task['id']}").json()
        return body if body["status"] in ("completed", "missed", "failed", "cancelled") else None

    done = until(finished, "the goto to finish", 60.0)
    assert done["status"] == "completed", done
    pose = rig.robot_state()["pose"]
    assert math.hypot(pose["x"] - 2.5, pose["y"] - 1.0) < 0.5
    far = post_goto(rig, 8.0, 1.0)  # behind the wall: the path goes over its top
    straight_s = math.hypot(8.0 - pose["x"], 1.0 - pose["y"]) / 1.0
    assert far["estimate"]["time_left_s"] > straight_s + 3.0
    rig.http.delete(f"/api/v1/tasks/{far['id']}")


def test_estop_zeroes_cmd_vel_within_two_cycles(rig: Rig) -> None:
    task = post_goto(rig, 0.0, 5.0)
    until(lambda: any(c["v"] > 0.05 for c in rig.cmds()[-5:]), "the robot to move")
    r = rig.http.post("/api/v1/robot/estop")
    assert r.status_code in (200, 202), r.text
    seen = len(rig.cmds())
    until(lambda: len(rig.cmds()) >= seen + 12, "twelve commands after the e-stop")
    after = rig.cmds()[seen:]
    first_zero = next(i for i, c in enumerate(after) if c["v"] == 0.0 and c["w"] == 0.0)
    assert first_zero <= 2, after[:5]
    assert all(c["v"] == 0.0 and c["w"] == 0.0 for c in after[first_zero:])
    assert rig.robot_state()["mode"] == "estopped"
    assert rig.http.post("/api/v1/robot/release").status_code in (200, 202)
    until(lambda: any(c["v"] != 0.0 for c in rig.cmds()[-3:]), "motion after the release")
    rig.http.delete(f"/api/v1/tasks/{task['id']}")


def test_silent_odometry_faults_the_robot_with_zero_velocity_then_it_recovers(rig: Rig) -> None:
    task = post_goto(rig, 2.0, 5.0)
    until(lambda: any(c["v"] != 0.0 for c in rig.cmds()[-3:]), "the robot to move")
    rig.tell("mute")
    state = until(
        lambda: (s := rig.robot_state())["mode"] == "fault" and s, "a fault without odometry"
    )
    assert "no odometry" in (state["fault"] or "") or "no odometry" in str(state["driver"])
    seen = len(rig.cmds())
    until(lambda: len(rig.cmds()) >= seen + 5, "commands during the fault")
    assert all(c["v"] == 0.0 and c["w"] == 0.0 for c in rig.cmds()[seen:])
    rig.tell("unmute")
    until(lambda: rig.robot_state()["mode"] == "running", "running again with odometry")
    until(lambda: any(c["v"] != 0.0 for c in rig.cmds()[-3:]), "motion after recovery")
    rig.http.delete(f"/api/v1/tasks/{task['id']}")
