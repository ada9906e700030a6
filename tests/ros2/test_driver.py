"""The ROS 2 driver against a Cyclone DDS peer playing the robot (same process, loopback)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import pytest

from app.robot.driver import DRIVE, DriveCommand, DriverMode
from app.robot.kinematics import DriveLimits
from app.robot.ros2 import Ros2Config, Ros2Driver, Topics
from app.robot.ros2 import messages as msg
from tests.ros2.conftest import FakeClock, Peer, apoll, poll


async def running_driver(config: Ros2Config, peer: Peer, clock: FakeClock) -> Ros2Driver:
    driver = Ros2Driver(dataclasses.replace(config, connect_timeout_s=0.1), clock=clock)
    await driver.start()

    async def up() -> bool:
        peer.odom()
        return (await driver.read(0.0)).mode is DriverMode.RUNNING

    assert await apoll(up)
    return driver


async def test_without_odometry_the_driver_faults_and_sends_zero(
    ros_config: Ros2Config, peer: Peer
) -> None:
    driver = Ros2Driver(
        ros_config.__class__(domain_id=ros_config.domain_id, connect_timeout_s=0.05)
    )
    await driver.start()
    obs = await driver.read(0.0)
    assert obs.mode is DriverMode.FAULT
    assert obs.fault == "no odometry on rt/odom yet"
    await driver.write({DRIVE: DriveCommand(0.5, 0.5)}, 0.0)
    assert poll(lambda: bool(peer.take()) or bool(peer.twists))
    assert all(t.linear.x == 0.0 and t.angular.z == 0.0 for t in peer.twists)
    await driver.close()


async def test_commands_are_ramped_within_the_limits(ros_config: Ros2Config, peer: Peer) -> None:
    clock = FakeClock()
    limits = DriveLimits(max_speed_mps=0.3, max_accel_mps2=1.0, max_angular_radps=1.0)
    config = Ros2Config(domain_id=ros_config.domain_id, limits=limits)
    driver = await running_driver(config, peer, clock)
    for _ in range(8):
        clock.t += 0.05
        peer.odom()
        await driver.read(0.0)
        await driver.write({DRIVE: DriveCommand(2.0, -3.0)}, 0.0)
    assert poll(lambda: len(peer.take()) >= 0 and len(peer.twists) >= 8)
    linear = [round(t.linear.x, 6) for t in peer.twists[-8:]]
    assert linear == [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.3]
    assert [round(t.angular.z, 6) for t in peer.twists[-8:]][:3] == [0.0, -0.2, -0.4]
    assert min(t.angular.z for t in peer.twists) == pytest.approx(-1.0)
    await driver.close()


async def test_silent_odometry_is_a_fault_with_zero_velocity_then_recovery(
    ros_config: Ros2Config, peer: Peer
) -> None:
    clock = FakeClock()
    config = Ros2Config(domain_id=ros_config.domain_id, limits=DriveLimits(max_accel_mps2=10.0))
    driver = await running_driver(config, peer, clock)
    await driver.write({DRIVE: DriveCommand(0.5, 0.0)}, 0.0)  # the ramp's first step: dt 0
    clock.t += 0.1
    await driver.write({DRIVE: DriveCommand(0.5, 0.0)}, 0.0)
    assert poll(lambda: any(t.linear.x > 0 for t in peer.take() + peer.twists))
    clock.t += 0.45  # 0.55 s since the last odometry
    obs = await driver.read(0.0)
    assert obs.mode is DriverMode.FAULT
    assert obs.fault == "no odometry on rt/odom for more than 0.5 s"
    assert obs.linear_mps == 0.0
    await driver.write({DRIVE: DriveCommand(0.5, 0.0)}, 0.0)
    assert poll(lambda: bool(peer.take()) and peer.twists[-1].linear.x == 0.0)
    assert driver.info()["faults"] == 1
    peer.odom(x=1.0)

    async def back() -> bool:
        return (await driver.read(0.0)).mode is DriverMode.RUNNING

    assert await apoll(back)
    clock.t += 0.05
    await driver.write({DRIVE: DriveCommand(0.5, 0.0)}, 0.0)
    assert poll(lambda: bool(peer.take()) and peer.twists[-1].linear.x == pytest.approx(0.5))
    await driver.close()


async def test_stop_and_close_end_in_zero_velocity_and_the_writer_leaves(
    ros_config: Ros2Config, peer: Peer
) -> None:
    clock = FakeClock()
    config = Ros2Config(domain_id=ros_config.domain_id, limits=DriveLimits(max_accel_mps2=10.0))
    driver = await running_driver(config, peer, clock)
    await driver.write({DRIVE: DriveCommand(0.4, 0.2)}, 0.0)
    clock.t += 0.1
    await driver.write({DRIVE: DriveCommand(0.4, 0.2)}, 0.0)
    await driver.stop()
    assert poll(lambda: len(peer.take()) >= 0 and len(peer.twists) >= 2)
    assert (peer.twists[-2].linear.x, peer.twists[-1].linear.x) == (pytest.approx(0.4), 0.0)
    clock.t += 0.1
    await driver.write({DRIVE: DriveCommand(0.4, 0.0)}, 0.0)
    await driver.close()
    assert poll(lambda: peer.cmd_r.get_matched_publications() == [])  # the writer left
    peer.take()
    assert peer.twists[-1].linear.x == 0.0 and peer.twists[-1].angular.z == 0.0
    assert (await driver.read(0.0)).mode is DriverMode.STOPPED
    await driver.close()  # twice is fine


async def test_pose_is_odometry_corrected_by_the_map_to_odom_transform(
    ros_config: Ros2Config, peer: Peer
) -> None:
    clock = FakeClock()
    driver = await running_driver(ros_config, peer, clock)
    peer.odom(x=1.0, y=0.0, yaw=0.0)
    assert await apoll(lambda: _pose_x(driver, 1.0))
    t = msg.TransformStamped(
        header=msg.Header(frame_id="map"),
        child_frame_id="odom",
        transform=msg.Transform(msg.Vector3(2.0, 3.0, 0.0), msg.quaternion_of(math.pi / 2)),
    )
    other = msg.TransformStamped(header=msg.Header(frame_id="odom"), child_frame_id="base_link")
    peer.tf_w.write(msg.TFMessage([other, t]))
    assert await apoll(lambda: _pose_x(driver, 2.0))
    pose = driver.pose
    assert (pose.x_m, pose.y_m, pose.heading_rad) == pytest.approx((2.0, 4.0, math.pi / 2))
    await driver.close()


async def _pose_x(driver: Ros2Driver, x: float) -> bool:
    return abs((await driver.read(0.0)).pose.x_m - x) < 1e-9


async def test_scans_become_range_fans_with_invalid_readings_at_max_range(
    ros_config: Ros2Config, peer: Peer
) -> None:
    driver = await running_driver(ros_config, peer, FakeClock())
    scan = msg.LaserScan(
        angle_min=-1.0,
        angle_max=1.0,
        angle_increment=0.5,
        range_min=0.1,
        range_max=4.0,
        ranges=[1.0, math.inf, math.nan, 0.01, 2.5],
    )
    peer.scan_w.write(scan)

    async def got() -> bool:
        return len((await driver.read(0.0)).ranges.ranges_m) == 5

    assert await apoll(got)
    ranges = (await driver.read(0.0)).ranges
    assert ranges.angles_rad == pytest.approx((-1.0, -0.5, 0.0, 0.5, 1.0))
    assert ranges.ranges_m == pytest.approx((1.0, 4.0, 4.0, 4.0, 2.5))
    assert ranges.max_range_m == 4.0
    await driver.close()


async def test_a_writer_leaving_gives_invalid_samples_that_are_skipped(
    ros_config: Ros2Config, peer: Peer
) -> None:
    driver = await running_driver(ros_config, peer, FakeClock())
    peer.odom(x=0.7)
    assert await apoll(lambda: _pose_x(driver, 0.7))
    peer.odom_w.__del__()  # the robot's odometry writer goes away

    async def skipped() -> bool:
        await driver.read(0.0)
        return driver.info()["invalid_samples"] > 0

    assert await apoll(skipped)
    obs = await driver.read(0.0)
    assert obs.pose.x_m == pytest.approx(0.7)
    await driver.close()


def test_topics_follow_the_namespace_and_overrides() -> None:
    cfg = Ros2Config(namespace="/robot1/", topics=Topics(odom="/wheel/odom", scan="base/scan"))
    assert cfg.topic("cmd_vel") == "rt/robot1/cmd_vel"
    assert cfg.topic("odom") == "rt/wheel/odom"
    assert cfg.topic("scan") == "rt/robot1/base/scan"
    assert cfg.topic("tf") == "rt/tf"
    assert Ros2Config().topic("map") == "rt/map"


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Ros2Config(domain_id=233), "ros_domain_id: 233 must be in 0..232"),
        (lambda: Ros2Config(namespace="bad ns"), "ros_namespace: 'bad ns' is not a valid"),
        (lambda: Ros2Config(topics=Topics(odom="two words")), "ros_odom_topic: topic: 'two"),
        (lambda: Ros2Config(odom_timeout_s=0.0), "odom_timeout_s: 0.0 must be a positive"),
    ],
)
def test_bad_configuration_is_refused_naming_the_option(
    build: Callable[[], Ros2Config], message: str
) -> None:
    with pytest.raises(ValueError) as err:
        build()
    assert str(err.value).startswith(message)


async def test_stop_and_close_before_start_publish_nothing_and_do_not_raise() -> None:
    driver = Ros2Driver(Ros2Config())
    await driver.stop()
    await driver.close()
    assert driver.info()["cmd_vel"] == 0 and driver.info()["stops"] == 1


async def test_a_domain_that_cannot_be_joined_is_disconnected_and_harmless(domain_id: int) -> None:
    driver = Ros2Driver(Ros2Config(domain_id=domain_id, interface="nosuch0"))
    await driver.start()
    obs = await driver.read(0.0)
    assert obs.mode is DriverMode.DISCONNECTED
    assert (obs.fault or "").startswith(f"DDS: cannot join domain {domain_id} on nosuch0:")
    await driver.write({DRIVE: DriveCommand(0.5, 0.0)}, 0.0)
    await driver.close()
    assert driver.info()["cmd_vel"] == 0


def test_options_become_the_driver_configuration() -> None:
    from app.robot.ros2.factory import ros2_config

    cfg = ros2_config(
        {"ros_namespace": "r1", "ros_domain_id": 9, "ros_odom_topic": "/odometry/filtered",
         "ros_peers": "127.0.0.1, 127.0.0.2", "ros_max_speed": 0.4, "ros_max_accel": 0.5}
    )  # fmt: skip
    assert (cfg.namespace, cfg.domain_id, cfg.peers) == ("r1", 9, ("127.0.0.1", "127.0.0.2"))
    assert cfg.topic("odom") == "rt/odometry/filtered" and cfg.topic("cmd_vel") == "rt/r1/cmd_vel"
    assert (cfg.limits.max_speed_mps, cfg.limits.max_accel_mps2) == (0.4, 0.5)
    assert ros2_config({"ros_peers": ""}).peers == ()
    with pytest.raises(ValueError, match=r"^--ros-interface: no network interface 'nosuch0'"):
        ros2_config({"ros_interface": "nosuch0"})
    with pytest.raises(ValueError, match=r"^--ros-domain-id: 300 must be in 0\.\.232"):
        ros2_config({"ros_domain_id": 300})
    with pytest.raises(ValueError, match=r"^--ros-max-speed: -1\.0 must be a positive number"):
        ros2_config({"ros_max_speed": -1})
