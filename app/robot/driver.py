"""The robot driver seam: one narrow async interface every driver implements.

Like httpx's transport, the seam is small on purpose: a driver declares its resources,
returns an :class:`Observation` when read, applies one command per resource when written,
and stops (zero velocity, safe state). The runtime owns the clock and passes ``now_s``
(seconds on the robot's clock) in; a simulated driver integrates its physics up to
``now_s``, a real driver may use it for its own watchdog.

Units are SI and carried in names: metres, radians, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Literal, Protocol, runtime_checkable

if TYPE_CHECKING:
    from app.robot.map import GridMap
    from app.robot.world import World

DRIVE = "drive"
CAMERA = "camera"
GRIPPER = "gripper"


class DriverMode(StrEnum):
    """What the driver says about the base."""

    RUNNING = "running"
    """Commands are applied."""
    STOPPED = "stopped"
    """Stopped on request (emergency stop or shutdown); zero velocity."""
    FAULT = "fault"
    """The driver or the hardware reports a fault; zero velocity."""
    DISCONNECTED = "disconnected"
    """The link to the robot is down; zero velocity is being commanded where possible."""


@dataclass(frozen=True, slots=True)
class Pose:
    x_m: float
    y_m: float
    heading_rad: float

    def distance_to(self, x_m: float, y_m: float) -> float:
        return math.hypot(x_m - self.x_m, y_m - self.y_m)


@dataclass(frozen=True, slots=True)
class Blob:
    """A colour blob seen by the camera.

    ``size`` is the blob's share of the image (0..1), growing as the robot nears the object;
    ``bearing_rad`` is the direction of the blob relative to the robot's heading
    (camera pan included), positive to the left; ``image_x`` is its horizontal position in
    the image, -1 (left edge) .. 1 (right edge), 0 when the camera is centred on it.
    """

    color: str
    size: float
    bearing_rad: float
    image_x: float
    object: str | None = None
    distance_m: float | None = None


@dataclass(frozen=True, slots=True)
class RangeScan:
    """Range readings around the robot: ``angles_rad`` relative to the heading."""

    angles_rad: tuple[float, ...] = ()
    ranges_m: tuple[float, ...] = ()
    max_range_m: float = 5.0

    def min_range(self, half_width_rad: float = math.pi) -> float:
        best = self.max_range_m
        for a, r in zip(self.angles_rad, self.ranges_m, strict=True):
            if abs(a) <= half_width_rad and r < best:
                best = r
        return best


@dataclass(frozen=True, slots=True)
class Observation:
    """Everything a driver knows this cycle. Immutable: behaviors read it, never write it."""

    t_s: float
    pose: Pose
    linear_mps: float = 0.0
    angular_radps: float = 0.0
    mode: DriverMode = DriverMode.RUNNING
    ranges: RangeScan = field(default_factory=RangeScan)
    camera_pan_rad: float | None = None
    blobs: tuple[Blob, ...] = ()
    holding: str | None = None
    fault: str | None = None
    status: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class DriveCommand:
    """Body velocities for a differential-drive base."""

    linear_mps: float = 0.0
    angular_radps: float = 0.0


STOP = DriveCommand(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class CameraCommand:
    """Pan the camera toward ``pan_rad`` (relative to the robot's heading); rate-limited."""

    pan_rad: float


@dataclass(frozen=True, slots=True)
class GripperCommand:
    """``grip`` takes hold of ``object`` if it is within reach; ``release`` lets go."""

    action: Literal["grip", "release", "hold"]
    object: str | None = None


Command = DriveCommand | CameraCommand | GripperCommand


def zero_commands(resources: Iterable[str]) -> dict[str, Command | None]:
    """Zero velocity on the drive, nothing for the other resources: the safe command."""
    return {name: STOP if name == DRIVE else None for name in resources}


@runtime_checkable
class RobotDriver(Protocol):
    """The seam between the runtime and a robot (simulated or real)."""

    @property
    def name(self) -> str: ...

    @property
    def resources(self) -> frozenset[str]:
        """The actuators this robot has (a subset of drive, camera, gripper, or more)."""
        ...

    async def start(self) -> None:
        """Connect and bring the robot to a safe, stopped state ready for commands."""
        ...

    async def read(self, now_s: float) -> Observation:
        """The robot's state at ``now_s``."""
        ...

    async def write(self, commands: Mapping[str, Command | None], now_s: float) -> None:
        """Apply one command per resource; ``None`` or a missing resource means idle/stop."""
        ...

    async def stop(self) -> None:
        """Zero velocity and a safe state now. Must not raise."""
        ...

    async def close(self) -> None:
        """Stop, then release the link. Must not raise."""
        ...

    def info(self) -> dict[str, Any]:
        """Static and diagnostic facts for the API (model, port, counters)."""
        ...


@dataclass(frozen=True, slots=True)
class WorldMap:
    """A map learnt from the robot (a ROS 2 ``map`` topic): the world and its planning grid.

    ``version`` counts the maps received (1 for the first), so a consumer swaps its map only
    when the version changes.
    """

    world: World
    grid: GridMap
    version: int
    frame_id: str = "map"
    stamp_s: float = 0.0


@runtime_checkable
class MapSource(Protocol):
    """A driver that also tells the world map (the runtime swaps the library's map when the
    version changes). Optional: most drivers have no such thing."""

    def world_map(self) -> WorldMap | None:
        """The newest map, ready to plan on; ``None`` while there is none. Must be cheap."""
        ...


class FakeDriver:
    """A scriptable in-memory driver for tests: records every write, moves by integration.

    The pose follows the last drive command with unicycle kinematics between reads, so
    tests can drive it to a goal without physics.
    """

    def __init__(
        self,
        pose: Pose | None = None,
        resources: frozenset[str] = frozenset({DRIVE, CAMERA, GRIPPER}),
        max_speed_mps: float = 1.0,
    ) -> None:
        self._pose = pose or Pose(0.0, 0.0, 0.0)
        self._resources = resources
        self._max_speed_mps = max_speed_mps
        self._cmd = STOP
        self._pan_rad = 0.0
        self._holding: str | None = None
        self._t_s: float | None = None
        self.mode = DriverMode.STOPPED
        self.fault: str | None = None
        self.writes: list[dict[str, Command | None]] = []
        self.stops = 0
        self.blobs: tuple[Blob, ...] = ()

    @property
    def name(self) -> str:
        return "fake"

    @property
    def resources(self) -> frozenset[str]:
        return self._resources

    async def start(self) -> None:
        self.mode = DriverMode.RUNNING

    async def read(self, now_s: float) -> Observation:
        if self._t_s is not None and now_s > self._t_s and self.mode is DriverMode.RUNNING:
            dt = now_s - self._t_s
            p = self._pose
            v = max(-self._max_speed_mps, min(self._max_speed_mps, self._cmd.linear_mps))
            w = self._cmd.angular_radps
            heading = p.heading_rad + w * dt
            self._pose = Pose(
                p.x_m + v * math.cos(heading) * dt,
                p.y_m + v * math.sin(heading) * dt,
                math.atan2(math.sin(heading), math.cos(heading)),
            )
        self._t_s = now_s
        running = self.mode is DriverMode.RUNNING
        return Observation(
            t_s=now_s,
            pose=self._pose,
            linear_mps=self._cmd.linear_mps if running else 0.0,
            angular_radps=self._cmd.angular_radps if running else 0.0,
            mode=self.mode,
            camera_pan_rad=self._pan_rad if CAMERA in self._resources else None,
            blobs=self.blobs,
            holding=self._holding,
            fault=self.fault,
        )

    async def write(self, commands: Mapping[str, Command | None], now_s: float) -> None:
        self.writes.append(dict(commands))
        drive = commands.get(DRIVE)
        self._cmd = drive if isinstance(drive, DriveCommand) else STOP
        cam = commands.get(CAMERA)
        if isinstance(cam, CameraCommand):
            self._pan_rad = cam.pan_rad
        grip = commands.get(GRIPPER)
        if isinstance(grip, GripperCommand):
            if grip.action == "grip" and grip.object is not None:
                self._holding = grip.object
            elif grip.action == "release":
                self._holding = None

    async def stop(self) -> None:
        self.stops += 1
        self._cmd = STOP

    async def close(self) -> None:
        await self.stop()
        self.mode = DriverMode.STOPPED

    def info(self) -> dict[str, Any]:
        return {"name": self.name, "writes": len(self.writes), "stops": self.stops}

    @property
    def last_drive(self) -> DriveCommand:
        return self._cmd
