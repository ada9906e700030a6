"""A ROS 2 robot written with rclpy (Fast DDS, ROS 2 Jazzy), for the end-to-end tests.

Run as a subprocess with ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``:
it integrates ``cmd_vel`` (unicycle, 50 Hz, zero after 0.5 s without a command) into
``odom``, publishes a map on ``map`` (reliable, transient local: a 12 x 8 m room with one
wall, origin (-1, -1)), and writes one JSON line per received ``cmd_vel`` to ``--out``
(``{"n": seq, "v": linear.x, "w": angular.z}``). Lines on stdin steer it: ``mute`` stops
publishing odometry, ``unmute`` resumes it, ``quit`` ends it. It prints ``ready`` once its
publishers exist and exits by itself after ``--max-s`` seconds. ``--namespace NS`` puts it
under a namespace; ``--sensor-odom`` publishes odometry best effort (sensor-data QoS).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

RES_M = 0.1
WIDTH, HEIGHT = 120, 80
ORIGIN = (-1.0, -1.0)
WALL_X_M, WALL_TOP_M = 5.0, 4.0
"""A wall from the bottom edge up to y = 4 at x = 5 (map frame)."""


def room() -> OccupancyGrid:
    grid = OccupancyGrid()
    grid.header.frame_id = "map"
    grid.info.resolution = RES_M
    grid.info.width, grid.info.height = WIDTH, HEIGHT
    grid.info.origin.position.x, grid.info.origin.position.y = ORIGIN
    cells = [0] * (WIDTH * HEIGHT)
    col = round((WALL_X_M - ORIGIN[0]) / RES_M)
    for row in range(round((WALL_TOP_M - ORIGIN[1]) / RES_M)):
        cells[row * WIDTH + col] = 100
    for row in range(HEIGHT):  # the room's outline
        for c in (0, WIDTH - 1):
            cells[row * WIDTH + c] = 100
    for c in range(WIDTH):
        cells[c] = cells[(HEIGHT - 1) * WIDTH + c] = 100
    grid.data = cells
    return grid


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--max-s", type=float, default=120.0)
    ap.add_argument("--namespace", default="")
    ap.add_argument("--sensor-odom", action="store_true", help="odom best effort (sensor QoS)")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("abbra_test_robot", namespace=args.namespace)
    odom_qos = qos_profile_sensor_data if args.sensor_odom else 10
    odom_pub = node.create_publisher(Odometry, "odom", odom_qos)
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    map_pub = node.create_publisher(OccupancyGrid, "map", latched)
    state = {"x": 0.0, "y": 0.0, "yaw": 0.0, "v": 0.0, "w": 0.0, "cmd_at": -1.0, "n": 0}
    flags = {"mute": False, "quit": False}
    out = open(args.out, "a", buffering=1)  # noqa: SIM115 - closed at the end of main

    def on_cmd(msg: Twist) -> None:
        state["v"], state["w"], state["cmd_at"] = msg.linear.x, msg.angular.z, time.monotonic()
        state["n"] += 1
        out.write(json.dumps({"n": state["n"], "v": msg.linear.x, "w": msg.angular.z}) + "\n")

    node.create_subscription(Twist, "cmd_vel", on_cmd, 10)

    def commands() -> None:
        for line in sys.stdin:
            word = line.strip()
            if word in ("mute", "unmute"):
                flags["mute"] = word == "mute"
            elif word == "quit":
                flags["quit"] = True
        flags["quit"] = True

    threading.Thread(target=commands, daemon=True).start()
    map_pub.publish(room())
    print("ready", flush=True)
    period, start = 0.02, time.monotonic()
    last = start
    while not flags["quit"] and time.monotonic() - start < args.max_s:
        rclpy.spin_once(node, timeout_sec=period)
        now = time.monotonic()
        dt, last = now - last, now
        fresh = now - state["cmd_at"] <= 0.5
        v, w = (state["v"], state["w"]) if fresh else (0.0, 0.0)
        state["yaw"] += w * dt
        state["x"] += v * math.cos(state["yaw"]) * dt
        state["y"] += v * math.sin(state["yaw"]) * dt
        if not flags["mute"]:
            odom = Odometry()
            odom.header.stamp = node.get_clock().now().to_msg()
            odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
            odom.pose.pose.position.x, odom.pose.pose.position.y = state["x"], state["y"]
            odom.pose.pose.orientation.z = math.sin(state["yaw"] / 2)
            odom.pose.pose.orientation.w = math.cos(state["yaw"] / 2)
            odom.twist.twist.linear.x, odom.twist.twist.angular.z = v, w
            odom_pub.publish(odom)
    out.close()
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
