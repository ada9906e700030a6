"""A ROS-2-wire simulated base: a unicycle that integrates ``cmd_vel`` into ``odom``.

For demos and tests on one machine, without ROS::

    python -m app.robot.ros2.sim --ros-domain-id 42          # or: abbra ros2-sim
    abbra serve --driver ros2 --ros-domain-id 42

Each step (``rate_hz``, 50 by default) follows ir-sim's order: act (ramp toward the newest
``cmd_vel`` within :class:`~app.robot.kinematics.DriveLimits`; zero after ``cmd_timeout_s``
without one, as ROS base controllers do), integrate (:func:`app.robot.kinematics.step`),
sense (publish ``odom``; ``scan`` from the world's walls at ``scan_hz``). Odometry starts at
(0, 0) in the ``odom`` frame; the start pose in the world is the ``map`` -> ``odom``
transform it publishes on ``/tf``, and the world itself goes out once on ``map``
(transient local, so a late ABBRA still gets it), as a localizer and ``map_server`` would.
``mute_odom`` silences odometry (a lost base) without stopping the rest.
"""

from __future__ import annotations

import argparse
import math
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from app.robot.driver import Pose
from app.robot.kinematics import BaseState, DriveLimits, step
from app.robot.map import GridMap
from app.robot.ros2 import messages as msg
from app.robot.ros2.config import Ros2Config
from app.robot.ros2.dds import Participant, default_qos, latched_qos, sensor_qos
from app.robot.ros2.mapmsg import occupancy_of
from app.robot.sim.rays import WallRays
from app.robot.world import World, default_world


@dataclass(frozen=True, slots=True)
class SimBaseConfig:
    ros: Ros2Config = field(default_factory=Ros2Config)
    start: Pose = field(default_factory=lambda: Pose(2.0, 2.0, 0.0))
    limits: DriveLimits = field(default_factory=DriveLimits)
    rate_hz: float = 50.0
    scan_hz: float = 10.0
    scan_beams: int = 180
    scan_max_m: float = 8.0
    cmd_timeout_s: float = 0.5
    publish_map: bool = True
    base_frame: str = "base_link"


class SimBase:
    """The simulated base on DDS; :meth:`step` once per period, or :meth:`run` until stopped."""

    def __init__(self, world: World, config: SimBaseConfig | None = None) -> None:
        self.world = world
        self.config = cfg = config or SimBaseConfig()
        self.state = BaseState(0.0, 0.0, 0.0)
        self.rays = WallRays(world.all_walls())
        self.angles = np.linspace(-math.pi, math.pi, cfg.scan_beams, endpoint=False)
        self.mute_odom = False
        self.cmd = msg.Twist()
        self.cmd_at_s: float | None = None
        self.cmds_received = 0
        self.stop_event = threading.Event()
        ros = cfg.ros
        self._dds = Participant(ros.domain_id, ros.dds_xml())
        dp = self._dds.participant
        self._cmd = DataReader(dp, Topic(dp, ros.topic("cmd_vel"), msg.Twist), qos=default_qos())
        self._odom = DataWriter(dp, Topic(dp, ros.topic("odom"), msg.Odometry), qos=default_qos())
        self._scan = DataWriter(dp, Topic(dp, ros.topic("scan"), msg.LaserScan), qos=sensor_qos())
        self._tf = DataWriter(dp, Topic(dp, ros.topic("tf"), msg.TFMessage), qos=default_qos(100))
        self._map: DataWriter | None = None
        if cfg.publish_map:
            self._map = DataWriter(
                dp, Topic(dp, ros.topic("map"), msg.OccupancyGrid), qos=latched_qos()
            )
            self._map.write(occupancy_of(GridMap.from_world(world, inflate_m=0.0)))
        self._last_t: float | None = None
        self._next_scan_s = 0.0
        self._next_tf_s = 0.0

    @property
    def pose(self) -> Pose:
        """The base in the world (the map frame)."""
        s, p = self.state, self.config.start
        c, n = math.cos(p.heading_rad), math.sin(p.heading_rad)
        return Pose(
            p.x_m + c * s.x_m - n * s.y_m,
            p.y_m + n * s.x_m + c * s.y_m,
            p.heading_rad + s.heading_rad,
        )

    def step(self, now_s: float) -> None:
        """Act, integrate, sense at ``now_s`` (seconds on any monotonic clock)."""
        cfg = self.config
        for sample in self._cmd.take(64):
            if not isinstance(sample, InvalidSample):
                self.cmd, self.cmd_at_s = sample, now_s
                self.cmds_received += 1
        fresh = self.cmd_at_s is not None and now_s - self.cmd_at_s <= cfg.cmd_timeout_s
        v = self.cmd.linear.x if fresh else 0.0
        w = self.cmd.angular.z if fresh else 0.0
        dt = 0.0 if self._last_t is None else max(0.0, min(0.2, now_s - self._last_t))
        self._last_t = now_s
        self.state = step(self.state, v, w, cfg.limits, dt)
        stamp = msg.stamp_of(time.time())
        if not self.mute_odom:
            self._odom.write(self._odometry(stamp))
        if now_s >= self._next_tf_s:
            self._next_tf_s = now_s + 0.1
            self._tf.write(self._transform(stamp))
        if now_s >= self._next_scan_s:
            self._next_scan_s = now_s + 1.0 / cfg.scan_hz
            self._scan.write(self._laser(stamp))

    def run(self, duration_s: float | None = None) -> None:
        """Step at ``rate_hz`` (absolute deadlines, no drift) until :attr:`stop_event` is set."""
        period = 1.0 / self.config.rate_hz
        start = next_s = time.monotonic()
        while not self.stop_event.is_set():
            now = time.monotonic()
            if duration_s is not None and now - start >= duration_s:
                break
            self.step(now)
            next_s += period
            if next_s < now - period:
                next_s = now
            self.stop_event.wait(max(0.0, next_s - time.monotonic()))

    def close(self) -> None:
        self._dds.close()

    # --- messages -----------------------------------------------------------------------
    def _odometry(self, stamp: msg.Time) -> msg.Odometry:
        s, ros = self.state, self.config.ros
        return msg.Odometry(
            header=msg.Header(stamp, ros.odom_frame),
            child_frame_id=self.config.base_frame,
            pose=msg.PoseWithCovariance(
                pose=msg.Pose(msg.Point(s.x_m, s.y_m, 0.0), msg.quaternion_of(s.heading_rad))
            ),
            twist=msg.TwistWithCovariance(
                twist=msg.Twist(
                    msg.Vector3(s.linear_mps, 0.0, 0.0), msg.Vector3(0.0, 0.0, s.angular_radps)
                )
            ),
        )

    def _transform(self, stamp: msg.Time) -> msg.TFMessage:
        p, ros = self.config.start, self.config.ros
        t = msg.TransformStamped(
            header=msg.Header(stamp, ros.map_frame),
            child_frame_id=ros.odom_frame,
            transform=msg.Transform(
                msg.Vector3(p.x_m, p.y_m, 0.0), msg.quaternion_of(p.heading_rad)
            ),
        )
        return msg.TFMessage([t])

    def _laser(self, stamp: msg.Time) -> msg.LaserScan:
        cfg, p = self.config, self.pose
        ranges = self.rays.cast(p.x_m, p.y_m, self.angles + p.heading_rad, cfg.scan_max_m)
        inc = 2.0 * math.pi / cfg.scan_beams
        return msg.LaserScan(
            header=msg.Header(stamp, "base_scan"),
            angle_min=-math.pi,
            angle_max=math.pi - inc,
            angle_increment=inc,
            scan_time=1.0 / cfg.scan_hz,
            range_min=0.05,
            range_max=cfg.scan_max_m,
            ranges=[float(r) for r in ranges],
        )


def run_sim(args: argparse.Namespace) -> int:
    """``abbra ros2-sim``: run the simulated base until SIGINT/SIGTERM (or ``--duration``)."""
    from app.robot.rmp.factory import parse_pose
    from app.robot.ros2.factory import ros2_config

    world, start = default_world(), Pose(2.0, 2.0, 0.0)
    if args.scenario:
        from app.robot.setup import load_scenario_setup

        scen = load_scenario_setup(args.scenario)
        world, start = scen.world, scen.pose
    if args.start_pose:
        start = parse_pose(args.start_pose)
    ros = ros2_config(args)
    base = SimBase(world, SimBaseConfig(ros=ros, start=start, publish_map=not args.no_map))
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: base.stop_event.set())
    print(
        f"abbra ros2-sim: base on domain {ros.domain_id}, {ros.topic('cmd_vel')} -> "
        f"{ros.topic('odom')}, start {start.x_m:g},{start.y_m:g},{start.heading_rad:g}",
        flush=True,
    )
    try:
        base.run(args.duration)
    finally:
        base.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    from app.robot.ros2.cli import add_sim_arguments

    parser = argparse.ArgumentParser(prog="python -m app.robot.ros2.sim", description=__doc__)
    add_sim_arguments(parser)
    return run_sim(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
