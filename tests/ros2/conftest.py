"""Shared pieces of the ROS 2 tests: a fresh DDS domain per test, a robot-side peer, polling.

Every participant is on loopback without multicast (the driver's default configuration),
and each test gets its own domain id, spread by the process id so two test runs on one
machine do not meet.
"""

from __future__ import annotations

import asyncio
import itertools
import os
import time
from collections.abc import Awaitable, Callable, Iterator

import pytest
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from app.robot.ros2 import Ros2Config
from app.robot.ros2 import messages as msg
from app.robot.ros2.dds import Participant, default_qos, latched_qos, sensor_qos

_IDS = itertools.count((os.getpid() * 7) % 200)

WAIT_S = 30.0
"""Upper bound of every wait for DDS delivery (discovery on a loaded machine included)."""


@pytest.fixture
def domain_id() -> int:
    return 1 + next(_IDS) % 231


def poll(pred: Callable[[], bool], timeout_s: float = WAIT_S, every_s: float = 0.01) -> bool:
    """Call ``pred`` until true or ``timeout_s`` passed; its last answer."""
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            return pred()
        time.sleep(every_s)
    return True


async def apoll(
    pred: Callable[[], Awaitable[bool]], timeout_s: float = WAIT_S, every_s: float = 0.01
) -> bool:
    deadline = time.monotonic() + timeout_s
    while not await pred():
        if time.monotonic() > deadline:
            return await pred()
        await asyncio.sleep(every_s)
    return True


class Peer:
    """The robot's side of the wire: writes odom/scan/tf/map, reads cmd_vel (all kept)."""

    def __init__(self, config: Ros2Config) -> None:
        self.config = config
        self.dds = Participant(config.domain_id, config.dds_xml())
        dp = self.dds.participant
        self.odom_w = DataWriter(
            dp, Topic(dp, config.topic("odom"), msg.Odometry), qos=default_qos()
        )
        self.scan_w = DataWriter(
            dp, Topic(dp, config.topic("scan"), msg.LaserScan), qos=sensor_qos()
        )
        self.tf_w = DataWriter(dp, Topic(dp, config.topic("tf"), msg.TFMessage), qos=default_qos())
        self.map_w = DataWriter(
            dp, Topic(dp, config.topic("map"), msg.OccupancyGrid), qos=latched_qos()
        )
        self.cmd_r = DataReader(
            dp, Topic(dp, config.topic("cmd_vel"), msg.Twist), qos=default_qos()
        )
        self.twists: list[msg.Twist] = []
        self.invalid = 0

    def odom(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0, v: float = 0.0) -> None:
        self.odom_w.write(
            msg.Odometry(
                header=msg.Header(msg.stamp_of(time.time()), "odom"),
                pose=msg.PoseWithCovariance(
                    pose=msg.Pose(msg.Point(x, y, 0.0), msg.quaternion_of(yaw))
                ),
                twist=msg.TwistWithCovariance(twist=msg.Twist(msg.Vector3(v, 0.0, 0.0))),
            )
        )

    def take(self) -> list[msg.Twist]:
        """The twists that arrived since the last call (also appended to ``twists``)."""
        new = []
        for s in self.cmd_r.take(256):
            if isinstance(s, InvalidSample):
                self.invalid += 1
            else:
                new.append(s)
        self.twists += new
        return new

    def close(self) -> None:
        self.dds.close()


@pytest.fixture
def ros_config(domain_id: int) -> Ros2Config:
    return Ros2Config(domain_id=domain_id, connect_timeout_s=WAIT_S)


@pytest.fixture
def peer(ros_config: Ros2Config) -> Iterator[Peer]:
    p = Peer(ros_config)
    yield p
    p.close()


class FakeClock:
    """The driver's clock, moved by the test."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t
