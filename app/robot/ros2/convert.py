"""ROS 2 messages to and from ABBRA's types: pure functions, tested by value.

* :func:`range_scan_of`: a ``LaserScan`` becomes a :class:`~app.robot.driver.RangeScan`
  (angles relative to the heading, the laser assumed aligned with the base); readings
  outside ``[range_min, range_max]``, ``inf`` and ``NaN`` mean "nothing seen" (ROS's rule)
  and read ``range_max``; long scans are thinned to at most ``max_beams``.
* :func:`transform_of`: the ``parent`` -> ``child`` transform in a ``TFMessage`` as
  ``(x, y, yaw)``, or ``None`` when the message does not carry it.
* :func:`pose_in`: a pose in the child frame expressed in the parent frame.
* :func:`twist_of`: a drive command as a ``Twist``.
* :func:`summary_ms`: p50/p99/max of samples in seconds, as milliseconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from app.robot.driver import DriveCommand, Pose, RangeScan
from app.robot.kinematics import wrap_angle
from app.robot.ros2 import messages as msg
from app.runtime.metrics import percentile

Transform2D = tuple[float, float, float]
"""(x, y, yaw): a planar transform."""


def range_scan_of(scan: msg.LaserScan, max_beams: int = 360) -> RangeScan:
    max_r = float(scan.range_max)
    if not (math.isfinite(max_r) and max_r > 0):
        max_r = 5.0
    n = len(scan.ranges)
    if n == 0:
        return RangeScan(max_range_m=max_r)
    stride = max(1, math.ceil(n / max_beams))
    lo = float(scan.range_min)
    angles, values = [], []
    for i in range(0, n, stride):
        r = float(scan.ranges[i])
        angles.append(wrap_angle(scan.angle_min + i * scan.angle_increment))
        values.append(r if math.isfinite(r) and lo <= r <= max_r else max_r)
    return RangeScan(tuple(angles), tuple(values), max_r)


def transform_of(tfm: msg.TFMessage, parent: str, child: str) -> Transform2D | None:
    """The newest ``parent`` -> ``child`` transform in the message (frame names without a
    leading ``/``, as tf2 compares them)."""
    parent, child = parent.lstrip("/"), child.lstrip("/")
    found: Transform2D | None = None
    for t in tfm.transforms:
        if t.header.frame_id.lstrip("/") == parent and t.child_frame_id.lstrip("/") == child:
            tr = t.transform
            found = (tr.translation.x, tr.translation.y, msg.yaw_of(tr.rotation))
    return found


def pose_in(parent_from_child: Transform2D, x: float, y: float, yaw: float) -> Pose:
    tx, ty, tyaw = parent_from_child
    c, s = math.cos(tyaw), math.sin(tyaw)
    return Pose(tx + c * x - s * y, ty + s * x + c * y, wrap_angle(tyaw + yaw))


def twist_of(cmd: DriveCommand) -> msg.Twist:
    return msg.Twist(
        msg.Vector3(cmd.linear_mps, 0.0, 0.0), msg.Vector3(0.0, 0.0, cmd.angular_radps)
    )


def summary_ms(values_s: Sequence[float]) -> dict[str, float] | None:
    """p50, p99 (nearest rank) and max of samples in seconds, as milliseconds; ``None`` if none."""
    if not values_s:
        return None
    samples = list(values_s)

    def ms(v: float) -> float:
        return round(v * 1000.0, 2)

    return {
        "p50": ms(percentile(samples, 50)),
        "p99": ms(percentile(samples, 99)),
        "max": ms(max(samples)),
        "n": len(samples),
    }
