"""Building a :class:`~app.robot.ros2.driver.Ros2Driver` from command-line options or settings.

::

    abbra serve --driver ros2 --ros-namespace robot1 --ros-domain-id 7
    abbra serve --driver ros2 --ros-interface eth0 --ros-peers ""   # multicast on eth0

``args_or_settings`` may be an ``argparse.Namespace`` or the service's settings (or any
object with the same attribute names); missing or ``None`` attributes take the defaults.
The domain id defaults to ``ROS_DOMAIN_ID`` from the environment, as for ROS itself.
"""

from __future__ import annotations

import math
import os
import socket
from typing import Any

from app.robot.kinematics import DriveLimits
from app.robot.ros2.config import Ros2Config, Topics
from app.robot.ros2.driver import Ros2Driver
from app.robot.ros2.options import TOPICS
from app.robot.world import World

OPEN_WORLD = World(size_m=(200.0, 200.0), origin_m=(-100.0, -100.0))
"""The world before the robot publishes a map: 200 m open space around the odometry origin,
distances straight lines (no planning grid)."""


def _get(source: Any, name: str) -> Any:
    if isinstance(source, dict):
        return source.get(name)
    return getattr(source, name, None)


def _positive(source: Any, name: str, default: float) -> float:
    value = _get(source, name)
    if value is None:
        return default
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"--{name.replace('_', '-')}: {value} must be a positive number")
    return value


def ros2_config(args_or_settings: Any) -> Ros2Config:
    """The driver configuration from options/settings (``ValueError`` naming the option)."""
    src = args_or_settings
    domain = _get(src, "ros_domain_id")
    if domain is None:
        env = os.environ.get("ROS_DOMAIN_ID", "").strip()
        try:
            domain = int(env) if env else 0
        except ValueError:
            raise ValueError(f"ROS_DOMAIN_ID: {env!r} is not a number") from None
    topics = Topics(**{n: str(v) for n in TOPICS if (v := _get(src, f"ros_{n}_topic")) is not None})
    peers_text = _get(src, "ros_peers")
    peers = (
        ("127.0.0.1",)
        if peers_text is None
        else tuple(p.strip() for p in str(peers_text).split(",") if p.strip())
    )
    max_speed = _positive(src, "ros_max_speed", 1.0)
    max_accel = _positive(src, "ros_max_accel", 1.0)
    max_turn = _positive(src, "ros_max_turn_rate", 1.5)
    limits = DriveLimits(
        max_speed_mps=max_speed,
        max_reverse_mps=min(0.5, max_speed),
        max_accel_mps2=max_accel,
        max_decel_mps2=2.0 * max_accel,
        max_angular_radps=max_turn,
        max_angular_accel_radps2=4.0,
    )
    interface = str(_get(src, "ros_interface") or "lo")
    names = [name for _, name in socket.if_nameindex()]
    if interface not in names:
        raise ValueError(
            f"--ros-interface: no network interface {interface!r} here ({', '.join(names)})"
        )
    try:
        return Ros2Config(
            namespace=str(_get(src, "ros_namespace") or ""),
            domain_id=int(domain),
            topics=topics,
            interface=interface,
            peers=peers,
            limits=limits,
        )
    except ValueError as exc:
        text = str(exc)
        name, _, rest = text.partition(":")
        raise ValueError(f"--{name.replace('_', '-')}:{rest}" if rest else text) from None


def make_ros2_driver(settings: Any) -> Ros2Driver:
    """The ROS 2 driver for ``abbra serve --driver ros2`` (``ValueError`` naming the option)."""
    return Ros2Driver(ros2_config(settings))
