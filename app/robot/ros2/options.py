"""The ROS 2 driver's command-line options and settings names (light: no DDS imported).

``abbra serve`` registers these on its parser for ``--driver ros2``; ``abbra ros2-sim``
shares them. :func:`app.robot.ros2.factory.ros2_config` reads them back.
"""

from __future__ import annotations

import argparse

TOPICS = ("cmd_vel", "odom", "scan", "map", "tf")
DEFAULT_TOPICS = {"cmd_vel": "cmd_vel", "odom": "odom", "scan": "scan", "map": "map", "tf": "/tf"}
ROS2_SETTINGS = (
    "ros_namespace",
    "ros_domain_id",
    *(f"ros_{name}_topic" for name in TOPICS),
    "ros_interface",
    "ros_peers",
    "ros_max_speed",
    "ros_max_accel",
    "ros_max_turn_rate",
)
"""The settings (and ``abbra serve`` options) of the ROS 2 driver."""


def add_ros2_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ROS 2 options (used with ``--driver ros2`` and by ``abbra ros2-sim``)."""
    g = parser.add_argument_group("ROS 2 (--driver ros2)")
    g.add_argument("--ros-namespace", metavar="NS", help="the robot's namespace (default none)")
    g.add_argument(
        "--ros-domain-id", type=int, metavar="N", help="DDS domain (default $ROS_DOMAIN_ID or 0)"
    )
    for name in TOPICS:
        g.add_argument(
            f"--ros-{name.replace('_', '-')}-topic",
            metavar="NAME",
            help=f"topic name (default {DEFAULT_TOPICS[name]})",
        )
    g.add_argument("--ros-interface", metavar="NAME", help="network interface for DDS (default lo)")
    g.add_argument(
        "--ros-peers",
        metavar="ADDR,...",
        help='unicast discovery peers (default 127.0.0.1; "" for multicast discovery)',
    )
    g.add_argument("--ros-max-speed", type=float, metavar="MPS", help="speed limit (default 1.0)")
    g.add_argument(
        "--ros-max-accel", type=float, metavar="MPS2", help="acceleration limit (default 1.0)"
    )
    g.add_argument(
        "--ros-max-turn-rate", type=float, metavar="RADPS", help="turn rate limit (default 1.5)"
    )
