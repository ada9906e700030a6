"""`Ros2Driver`: the :class:`~app.robot.driver.RobotDriver` for any ROS 2 base, over DDS.

ABBRA joins the robot's ROS graph as a plain Cyclone DDS participant (no ROS installed):

* every ``write()`` publishes one ``geometry_msgs/Twist`` on ``cmd_vel`` (so at the loop
  rate), ramped by :func:`app.robot.kinematics.limit_velocity` within the configured speed
  and acceleration limits; zero whenever the mode is not ``running``;
* every ``read()`` takes what arrived since the last cycle: the newest ``odom`` (pose and
  body velocity), ``scan`` (the range fan), ``tf`` (the ``map`` -> ``odom`` correction a
  localizer publishes) and ``map`` (occupancy grids, handed to a
  :class:`~app.robot.ros2.mapintake.MapIntake` that converts them off the loop into the
  :class:`~app.robot.driver.WorldMap` :meth:`Ros2Driver.world_map` hands out).
  Samples without data (a writer that left, a disposed instance) are counted and skipped.

Its own watchdog: no odometry for ``odom_timeout_s`` (0.5 s) is mode ``fault``, zero
velocity and the ramp back at zero; odometry returning is ``running`` again. ``stop()``
publishes zero at once; ``close()`` publishes zero as the last message, waits for the
readers to acknowledge it and deletes the writer (the readers see it leave) and the
participant.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from app.robot.driver import (
    DRIVE,
    STOP,
    Command,
    DriveCommand,
    DriverMode,
    Observation,
    Pose,
    RangeScan,
    WorldMap,
)
from app.robot.kinematics import limit_velocity
from app.robot.ros2 import messages as msg
from app.robot.ros2.config import Ros2Config
from app.robot.ros2.convert import (
    pose_in,
    range_scan_of,
    summary_ms,
    transform_of,
    twist_of,
)
from app.robot.ros2.dds import Participant, default_qos, latched_qos, sensor_qos
from app.robot.ros2.mapintake import MapIntake

log = logging.getLogger(__name__)

_TAKE = 64
"""Samples taken per reader per cycle (the newest wins; more than a cycle's worth)."""


class Ros2Driver:
    """Drive a ROS 2 base through ``cmd_vel``, reading ``odom``, ``scan``, ``tf`` and ``map``."""

    def __init__(
        self, config: Ros2Config | None = None, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.config = config or Ros2Config()
        self.clock = clock
        self._dds: Participant | None = None
        self._cmd_writer: DataWriter | None = None
        self._readers: dict[str, DataReader] = {}
        self._started = False
        self._closed = False
        self.last_error: str | None = None
        # what arrived
        self._odom: msg.Odometry | None = None
        self._odom_at_s: float | None = None
        self._scan: RangeScan | None = None
        self._map_to_odom: tuple[float, float, float] = (0.0, 0.0, 0.0)
        cfg = self.config
        self.maps = MapIntake(
            cfg.map_interval_s, cfg.map_inflate_m, cfg.map_resolution_m, f"ROS 2 {cfg.topic('map')}"
        )
        # what was sent
        self._out = STOP
        self._out_at_s: float | None = None
        self._mode = DriverMode.STOPPED
        self.counts = {
            "odom": 0,
            "scan": 0,
            "tf": 0,
            "invalid_samples": 0,
            "cmd_vel": 0,
            "faults": 0,
            "stops": 0,
        }
        self.send_times: deque[float] = deque(maxlen=512)
        self.odom_to_command_s: deque[float] = deque(maxlen=512)
        """Wall seconds from an odometry message's stamp to the command computed from it."""
        self._odom_stamp_wall: float | None = None

    # --- RobotDriver --------------------------------------------------------------------
    @property
    def name(self) -> str:
        return "ros2"

    @property
    def resources(self) -> frozenset[str]:
        return frozenset({DRIVE})

    @property
    def mode(self) -> DriverMode:
        return self._mode

    @property
    def fault(self) -> str | None:
        if self._mode is DriverMode.DISCONNECTED:
            return f"DDS: {self.last_error}"
        if self._mode is not DriverMode.FAULT:
            return None
        topic = self.config.topic("odom")
        if self._odom_at_s is None:
            return f"no odometry on {topic} yet"
        return f"no odometry on {topic} for more than {self.config.odom_timeout_s:g} s"

    async def start(self) -> None:
        if self._started:
            return
        self._started, self._closed = True, False
        try:
            self._open()
        except Exception as exc:  # a bad interface, a taken domain: report, do not crash
            cfg = self.config
            self.last_error = f"cannot join domain {cfg.domain_id} on {cfg.interface}: {exc}"
            self._mode = DriverMode.DISCONNECTED
            log.error("ROS 2 driver: %s", self.last_error)
            return
        self._mode = DriverMode.FAULT
        loop = asyncio.get_running_loop()  # wall time: the injected clock may stand still
        deadline = loop.time() + self.config.connect_timeout_s
        while loop.time() < deadline:
            self.poll()
            if self._mode is DriverMode.RUNNING:
                break
            await asyncio.sleep(0.02)
        if self._mode is not DriverMode.RUNNING:
            log.warning("ROS 2 driver: %s", self.fault)

    async def read(self, now_s: float) -> Observation:
        self.poll()
        running = self._mode is DriverMode.RUNNING
        linear = angular = 0.0
        if running and self._odom is not None:
            linear = float(self._odom.twist.twist.linear.x)
            angular = float(self._odom.twist.twist.angular.z)
        return Observation(
            t_s=now_s,
            pose=self.pose,
            linear_mps=linear,
            angular_radps=angular,
            mode=self._mode,
            ranges=self._scan if self._scan is not None else RangeScan(),
            fault=self.fault,
            status=self._status(),
        )

    async def write(self, commands: Mapping[str, Command | None], now_s: float) -> None:
        drive = commands.get(DRIVE)
        target = drive if isinstance(drive, DriveCommand) else STOP
        if self._mode is not DriverMode.RUNNING:
            target = STOP
            self._out = STOP  # the ramp restarts from zero after a fault
        now = self.clock()
        dt = 0.0 if self._out_at_s is None else max(0.0, min(0.3, now - self._out_at_s))
        v, w = limit_velocity(
            self._out.linear_mps,
            self._out.angular_radps,
            target.linear_mps,
            target.angular_radps,
            self.config.limits,
            dt,
        )
        self._out, self._out_at_s = DriveCommand(v, w), now
        self._publish(self._out)
        if self._odom_stamp_wall is not None and self._mode is DriverMode.RUNNING:
            age = time.time() - self._odom_stamp_wall
            if 0.0 <= age < 5.0:  # stamps on another clock (sim time, no NTP): no figure
                self.odom_to_command_s.append(age)
            self._odom_stamp_wall = None

    async def stop(self) -> None:
        """Zero velocity now (and the ramp from zero); does not latch."""
        self._out = STOP
        self._out_at_s = self.clock()
        self.counts["stops"] += 1
        self._publish(STOP)

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._started = False
        self._out = STOP
        writer = self._cmd_writer
        if writer is not None:
            self._publish(STOP)  # the last message: zero velocity
            try:  # let the readers have it before the writer goes (at most 0.5 s)
                await asyncio.to_thread(writer.wait_for_acks, duration(milliseconds=500))
            except Exception as exc:
                self.last_error = f"close: {exc}"
        self._cmd_writer = None
        self._readers = {}
        if writer is not None:
            writer.__del__()  # unregisters the instance: readers see the writer leave
        if self._dds is not None:
            self._dds.close()
            self._dds = None
        self.maps.close()
        self._mode = DriverMode.STOPPED

    def info(self) -> dict[str, Any]:
        cfg = self.config
        periods = [b - a for a, b in zip(self.send_times, list(self.send_times)[1:], strict=False)]
        return {
            "name": self.name,
            "domain_id": cfg.domain_id,
            "namespace": cfg.namespace or "/",
            "topics": {k: cfg.topic(k) for k in ("cmd_vel", "odom", "scan", "map", "tf")},
            "interface": cfg.interface,
            "mode": self._mode.value,
            "fault": self.fault,
            "max_speed_mps": cfg.limits.max_speed_mps,
            "max_accel_mps2": cfg.limits.max_accel_mps2,
            "send_period_ms": summary_ms(periods),
            "odom_to_command_ms": summary_ms(list(self.odom_to_command_s)),
            "map_version": wm.version if (wm := self.maps.current()) else None,
            "last_error": self.last_error,
            **self.counts,
            "map": self.maps.received,
            "map_errors": self.maps.errors,
            "map_error": self.maps.last_error,
        }

    # --- the map, for the runtime -------------------------------------------------------
    def world_map(self) -> WorldMap | None:
        """The newest map received on ``map`` (``None`` until one arrived and was converted)."""
        return self.maps.current()

    # --- internals ----------------------------------------------------------------------
    @property
    def pose(self) -> Pose:
        """The base in the map frame: odometry corrected by the ``map`` -> ``odom`` transform."""
        if self._odom is None:
            return Pose(*self._map_to_odom)
        p = self._odom.pose.pose
        return pose_in(self._map_to_odom, p.position.x, p.position.y, msg.yaw_of(p.orientation))

    def _open(self) -> None:
        cfg = self.config
        dds = Participant(cfg.domain_id, cfg.dds_xml())
        dp = dds.participant
        self._dds = dds
        self._cmd_writer = DataWriter(
            dp, Topic(dp, cfg.topic("cmd_vel"), msg.Twist), qos=default_qos()
        )
        self._readers = {
            "odom": DataReader(dp, Topic(dp, cfg.topic("odom"), msg.Odometry), qos=sensor_qos()),
            "scan": DataReader(dp, Topic(dp, cfg.topic("scan"), msg.LaserScan), qos=sensor_qos()),
            "tf": DataReader(dp, Topic(dp, cfg.topic("tf"), msg.TFMessage), qos=sensor_qos(100)),
        }
        maps = Topic(dp, cfg.topic("map"), msg.OccupancyGrid)
        self._readers["map"] = DataReader(dp, maps, qos=latched_qos())  # latched maps, late
        self._readers["map_live"] = DataReader(dp, maps, qos=default_qos(1))  # and volatile

    def _take(self, name: str, count: bool = True) -> list[Any]:
        """The valid samples waiting on one reader, oldest first (invalid ones counted)."""
        reader = self._readers.get(name)
        if reader is None:
            return []
        out = []
        for sample in reader.take(_TAKE):
            if isinstance(sample, InvalidSample):
                self.counts["invalid_samples"] += 1
            else:
                out.append(sample)
        if count:
            self.counts[name] += len(out)
        return out

    def poll(self) -> None:
        """Take what arrived on every reader and update the mode (``read()`` calls this)."""
        if self._dds is None:
            return
        now = self.clock()
        try:
            odoms = self._take("odom")
            if odoms:
                self._odom, self._odom_at_s = odoms[-1], now
                stamp = msg.seconds_of(odoms[-1].header.stamp)
                self._odom_stamp_wall = stamp if stamp > 0 else None
            scans = self._take("scan")
            if scans:
                self._scan = range_scan_of(scans[-1], self.config.scan_max_beams)
            for tfm in self._take("tf"):
                found = transform_of(tfm, self.config.map_frame, self.config.odom_frame)
                self._map_to_odom = found or self._map_to_odom
            self.maps.offer(self._take("map", False) + self._take("map_live", False))
            self.maps.step(now)
        except Exception as exc:  # never let a bad sample stop the loop
            self.last_error = f"read: {exc!r}"
            log.exception("ROS 2 driver: read failed")
        fresh = self._odom_at_s is not None and now - self._odom_at_s <= self.config.odom_timeout_s
        mode = DriverMode.RUNNING if fresh else DriverMode.FAULT
        if mode is not self._mode:
            was, self._mode = self._mode, mode
            if mode is DriverMode.FAULT and was is DriverMode.RUNNING:
                self.counts["faults"] += 1
                log.warning("ROS 2 driver: %s", self.fault)
            elif mode is DriverMode.RUNNING:
                log.info("ROS 2 driver: odometry on %s, running", self.config.topic("odom"))

    def _publish(self, cmd: DriveCommand) -> None:
        writer = self._cmd_writer
        if writer is None:
            return
        twist = twist_of(cmd)
        try:
            writer.write(twist)
        except Exception as exc:  # must not raise out of stop()/close()
            self.last_error = f"cmd_vel: {exc}"
            return
        self.counts["cmd_vel"] += 1
        self.send_times.append(self.clock())

    def _status(self) -> dict[str, Any]:
        age = (
            None if self._odom_at_s is None else round(max(0.0, self.clock() - self._odom_at_s), 3)
        )
        return {
            "odom_age_s": age,
            "map_version": wm.version if (wm := self.maps.current()) else None,
        }
