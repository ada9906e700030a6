"""The pure conversions between ROS 2 messages and ABBRA's types, by value."""

from __future__ import annotations

import math

import pytest

from app.robot.driver import DriveCommand
from app.robot.ros2 import messages as msg
from app.robot.ros2.convert import pose_in, range_scan_of, transform_of, twist_of


def tf(parent: str, child: str, x: float, y: float, yaw: float) -> msg.TransformStamped:
    return msg.TransformStamped(
        header=msg.Header(frame_id=parent),
        child_frame_id=child,
        transform=msg.Transform(msg.Vector3(x, y, 0.0), msg.quaternion_of(yaw)),
    )


@pytest.mark.parametrize(
    ("transform", "odom", "expected"),
    [
        ((0.0, 0.0, 0.0), (1.0, 2.0, 0.3), (1.0, 2.0, 0.3)),
        ((2.0, 3.0, math.pi / 2), (1.0, 0.0, 0.0), (2.0, 4.0, math.pi / 2)),
        ((-1.0, 0.0, math.pi), (1.0, 1.0, math.pi / 2), (-2.0, -1.0, -math.pi / 2)),
    ],
)
def test_a_pose_in_odom_is_expressed_in_the_map_frame(
    transform: tuple[float, float, float],
    odom: tuple[float, float, float],
    expected: tuple[float, float, float],
) -> None:
    pose = pose_in(transform, *odom)
    assert (pose.x_m, pose.y_m, pose.heading_rad) == pytest.approx(expected)


def test_the_newest_map_to_odom_transform_is_found_whatever_the_slashes() -> None:
    m = msg.TFMessage(
        [
            tf("odom", "base_link", 9.0, 9.0, 0.0),
            tf("/map", "odom", 1.0, 2.0, 0.5),
            tf("map", "/odom", 3.0, 4.0, -0.5),
        ]
    )
    assert transform_of(m, "map", "odom") == pytest.approx((3.0, 4.0, -0.5))
    assert transform_of(m, "map", "base_link") is None


def test_long_scans_are_thinned_and_bad_readings_read_max_range() -> None:
    n = 720
    scan = msg.LaserScan(
        angle_min=-math.pi,
        angle_increment=2 * math.pi / n,
        range_min=0.1,
        range_max=10.0,
        ranges=[0.05 if i % 4 == 2 else 1.0 + i / n for i in range(n)],
    )
    out = range_scan_of(scan, max_beams=180)
    assert len(out.ranges_m) == 180
    assert out.angles_rad[1] - out.angles_rad[0] == pytest.approx(4 * 2 * math.pi / n)
    assert out.ranges_m[:2] == pytest.approx((1.0, 1.0 + 4 / n))
    assert range_scan_of(msg.LaserScan(range_max=math.inf)).max_range_m == 5.0
    two = range_scan_of(scan, max_beams=360)
    assert two.ranges_m[1] == 10.0  # reading 2 was below range_min


def test_a_drive_command_is_a_twist_in_the_base_frame() -> None:
    t = twist_of(DriveCommand(0.4, -0.2))
    assert (t.linear.x, t.linear.y, t.linear.z) == (0.4, 0.0, 0.0)
    assert (t.angular.x, t.angular.y, t.angular.z) == (0.0, 0.0, -0.2)
