"""``abbra ros2-sim``: the ROS-2-wire simulated base, for trying ``--driver ros2`` on one machine.

::

    abbra ros2-sim --ros-domain-id 42 &
    abbra serve --driver ros2 --ros-domain-id 42

Light to import (``abbra --help`` must stay quick): the simulation loads on use.
"""

from __future__ import annotations

import argparse

from app.robot.ros2.options import add_ros2_arguments


def add_sim_arguments(parser: argparse.ArgumentParser) -> None:
    add_ros2_arguments(parser)
    parser.add_argument("--scenario", metavar="NAME_OR_PATH", help="the world of a scenario")
    parser.add_argument("--start-pose", metavar="X,Y,HEADING", help="start pose (default 2,2,0)")
    parser.add_argument("--no-map", action="store_true", help="do not publish the world on map")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "ros2-sim",
        help="a simulated ROS 2 base on DDS (cmd_vel in; odom, scan, tf, map out)",
        description="A unicycle that integrates cmd_vel into odom and publishes scan from the "
        "world's walls, the map (transient local) and the map -> odom transform, on DDS with "
        "ROS 2's types and QoS. Runs until Ctrl-C (or --duration).",
    )
    add_sim_arguments(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from app.robot.ros2.sim import run_sim

    return run_sim(args)
