"""`Ros2Config`: everything tunable about the ROS 2 driver, validated, with safe defaults.

Which ROS graph (domain id, namespace, topic names, frames), how DDS discovers it (one
network interface and unicast peers; loopback by default), how the base may move (the
:class:`~app.robot.kinematics.DriveLimits` ramp the driver applies to every command) and
how long ``odom`` may stay silent before the base counts as lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from app.robot.kinematics import DriveLimits
from app.robot.ros2.dds import MAX_DOMAIN_ID, cyclone_config, dds_topic, normalise_namespace
from app.robot.ros2.options import DEFAULT_TOPICS, TOPICS


@dataclass(frozen=True, slots=True)
class Topics:
    """ROS topic names, relative (under the namespace) unless they start with ``/``."""

    cmd_vel: str = DEFAULT_TOPICS["cmd_vel"]
    odom: str = DEFAULT_TOPICS["odom"]
    scan: str = DEFAULT_TOPICS["scan"]
    map: str = DEFAULT_TOPICS["map"]
    tf: str = DEFAULT_TOPICS["tf"]


@dataclass(frozen=True, slots=True)
class Ros2Config:
    namespace: str = ""
    domain_id: int = 0
    topics: Topics = field(default_factory=Topics)
    map_frame: str = "map"
    odom_frame: str = "odom"
    interface: str = "lo"
    """The one network interface DDS uses (``lo``: this machine only)."""
    peers: tuple[str, ...] = ("127.0.0.1",)
    """Unicast discovery peers; empty: multicast discovery on ``interface``."""
    dds_config: str | None = None
    """A complete Cyclone DDS XML (or ``file://`` URI) used instead of the generated one."""
    limits: DriveLimits = field(default_factory=DriveLimits)
    odom_timeout_s: float = 0.5
    """No odometry for this long: mode ``fault`` and zero velocity until it returns."""
    connect_timeout_s: float = 2.0
    """``start()`` waits at most this long for the first odometry."""
    map_inflate_m: float = 0.4
    """A received map's obstacles grow by this much for planning (the robot's radius)."""
    map_resolution_m: float | None = None
    """Plan a finer map at this coarser resolution (blocks of cells merged)."""
    map_interval_s: float = 5.0
    """A newer map is taken at most this often (SLAM republishes its map every few seconds)."""
    scan_max_beams: int = 360

    def __post_init__(self) -> None:
        normalise_namespace(self.namespace)
        if not 0 <= self.domain_id <= MAX_DOMAIN_ID:
            raise ValueError(f"ros_domain_id: {self.domain_id} must be in 0..{MAX_DOMAIN_ID}")
        for name in TOPICS:
            try:
                dds_topic(getattr(self.topics, name), self.namespace)
            except ValueError as exc:
                raise ValueError(f"ros_{name}_topic: {exc}") from None
        for name in ("odom_timeout_s", "connect_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: {value!r} must be a positive number of seconds")
        if not (math.isfinite(self.map_interval_s) and self.map_interval_s >= 0):
            raise ValueError(f"map_interval_s: {self.map_interval_s!r} must be >= 0")
        if not (math.isfinite(self.map_inflate_m) and self.map_inflate_m >= 0):
            raise ValueError(f"map_inflate_m: {self.map_inflate_m!r} must be >= 0")
        if self.scan_max_beams < 1:
            raise ValueError(f"scan_max_beams: {self.scan_max_beams} must be >= 1")
        if not self.interface:
            raise ValueError("ros_interface: a network interface name is required (e.g. lo)")

    def topic(self, name: str) -> str:
        """The DDS topic of one of :class:`Topics`' fields (``"odom"`` -> ``rt/ns/odom``)."""
        return dds_topic(getattr(self.topics, name), self.namespace)

    def dds_xml(self) -> str:
        return self.dds_config or cyclone_config(self.interface, self.peers)
