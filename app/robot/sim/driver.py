"""The simulated robot behind the :class:`RobotDriver` seam.

:class:`SimDriver` owns a pymunk world built from a :class:`World` (see ``physics.py``), a pan
camera (``camera.py``), a range fan (``ranges.py``) and a one-object gripper. Time is the
caller's: ``advance(now_s)`` integrates whole fixed physics steps (``physics_dt_s``) from the
first time it was given up to ``now_s``, in a fixed order per step (ramp the base velocity
toward the command within the limits, step the physics, pan the camera), then senses once so
every reading of one observation sees the same world. Step counts, not summed floats, carry
the time, so a long run does not drift. Noise comes from one seeded ``numpy`` Generator, so
equal seeds and commands give equal runs.

``advance`` / ``apply`` are the synchronous fast path for headless scenario runs; the async
``read`` / ``write`` of the protocol are thin wrappers. ``stop()`` zeroes the velocity at once
(the next ``write`` may drive again); ``inject_fault`` holds the base still until cleared.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from app.robot.driver import (
    CAMERA,
    DRIVE,
    GRIPPER,
    STOP,
    CameraCommand,
    Command,
    DriveCommand,
    DriverMode,
    GripperCommand,
    Observation,
    Pose,
)
from app.robot.kinematics import limit_velocity, wrap_angle
from app.robot.sim.camera import PanCamera
from app.robot.sim.config import SimConfig
from app.robot.sim.physics import Physics
from app.robot.sim.ranges import beam_angles, scan
from app.robot.sim.rays import WallRays
from app.robot.world import World, WorldObject


class SimDriver:
    """A Segway RMP-like differential-drive base with a pan camera, range fan and gripper."""

    def __init__(
        self,
        world: World,
        pose: Pose | None = None,
        config: SimConfig | None = None,
        holding: str | None = None,
    ) -> None:
        self.world = world
        self.config = config or SimConfig()
        start = pose or Pose(1.0, 1.0, 0.0)
        if not all(math.isfinite(v) for v in (start.x_m, start.y_m, start.heading_rad)):
            raise ValueError(f"pose must be finite, got {start!r}")
        if not world.contains(start.x_m, start.y_m):
            raise ValueError(f"pose: ({start.x_m}, {start.y_m}) is outside the world")
        self._objects: dict[str, WorldObject] = {o.name: o for o in world.objects}
        self._held: WorldObject | None = None
        if holding is not None:
            held = self._objects.pop(holding, None)
            if held is None:
                raise ValueError(f"holding: unknown object {holding!r}")
            self._held = held
        self._limits = self.config.limits
        self._physics = Physics(
            world.all_walls(), start.x_m, start.y_m, start.heading_rad, self.config.radius_m
        )
        self._rays = WallRays(world.all_walls())
        self._camera = PanCamera(self.config)
        self._angles = beam_angles(self.config)
        self._rng = np.random.default_rng(self.config.seed)
        self._cmd = STOP
        self._v_mps = 0.0
        self._w_radps = 0.0
        self._t0_s: float | None = None
        self._steps = 0
        self._trail_every = max(1, round(self.config.trail_every_s / self.config.physics_dt_s))
        self._trail: deque[tuple[float, float]] = deque(maxlen=self.config.trail_length)
        self._trail.append((start.x_m, start.y_m))
        self.mode = DriverMode.RUNNING
        self.fault: str | None = None
        self.gripper_result: str | None = None
        """What the last grip/release did ("gripped", "released", or why it did nothing)."""
        self.bad_commands = 0
        self.stops = 0

    # ----- the protocol -------------------------------------------------------------------

    @property
    def name(self) -> str:
        return "sim"

    @property
    def resources(self) -> frozenset[str]:
        return frozenset({DRIVE, CAMERA, GRIPPER})

    async def start(self) -> None:
        self._halt()
        if self.mode is not DriverMode.FAULT:
            self.mode = DriverMode.RUNNING

    async def read(self, now_s: float) -> Observation:
        return self.advance(now_s)

    async def write(self, commands: Mapping[str, Command | None], now_s: float) -> None:
        self.apply(commands)

    async def stop(self) -> None:
        self.stops += 1
        self._halt()

    async def close(self) -> None:
        self._halt()
        self.mode = DriverMode.STOPPED

    def info(self) -> dict[str, Any]:
        cfg = self.config
        return {
            "name": self.name,
            "model": "simulated Segway RMP (pymunk)",
            "seed": cfg.seed,
            "physics_dt_s": cfg.physics_dt_s,
            "radius_m": cfg.radius_m,
            "max_speed_mps": cfg.max_speed_mps,
            "camera_fov_rad": cfg.camera_fov_rad,
            "sim_time_s": self.t_s,
            "steps": self._steps,
            "collisions": self._physics.collisions,
            "bad_commands": self.bad_commands,
            "stops": self.stops,
        }

    # ----- the synchronous fast path ------------------------------------------------------

    @property
    def t_s(self) -> float:
        """Simulated time reached (the first ``advance`` time plus whole steps)."""
        return (self._t0_s or 0.0) + self._steps * self.config.physics_dt_s

    def advance(self, now_s: float) -> Observation:
        """Integrate fixed steps up to ``now_s`` and sense. Earlier times only sense."""
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s!r}")
        if self._t0_s is None:
            self._t0_s = now_s
        target = math.floor((now_s - self._t0_s) / self.config.physics_dt_s + 1e-9)
        while self._steps < target:
            self._step()
        return self._observe(now_s)

    def apply(self, commands: Mapping[str, Command | None]) -> None:
        """Hold these commands until the next ``apply``; ``None``/missing = idle."""
        drive = commands.get(DRIVE)
        if isinstance(drive, DriveCommand):
            if math.isfinite(drive.linear_mps) and math.isfinite(drive.angular_radps):
                self._cmd = drive
            else:
                self.bad_commands += 1
                self._cmd = STOP
        else:
            if drive is not None:
                self.bad_commands += 1
            self._cmd = STOP
        cam = commands.get(CAMERA)
        if isinstance(cam, CameraCommand) and math.isfinite(cam.pan_rad):
            self._camera.command(cam.pan_rad)
        else:
            if cam is not None:
                self.bad_commands += 1
            self._camera.command(self._camera.pan_rad)  # idle: stay where it points
        grip = commands.get(GRIPPER)
        if isinstance(grip, GripperCommand):
            self._gripper(grip)
        elif grip is not None:
            self.bad_commands += 1

    def inject_fault(self, reason: str) -> None:
        """Make the base report a fault and stand still until :meth:`clear_fault`."""
        self.fault = reason
        self.mode = DriverMode.FAULT
        self._halt()

    def clear_fault(self) -> None:
        self.fault = None
        self.mode = DriverMode.RUNNING

    # ----- state for the API and the dashboard --------------------------------------------

    @property
    def pose(self) -> Pose:
        x, y, h = self._physics.pose
        return Pose(x, y, wrap_angle(h))

    @property
    def holding(self) -> str | None:
        return None if self._held is None else self._held.name

    @property
    def camera_pan_rad(self) -> float:
        return self._camera.pan_rad

    @property
    def trail(self) -> list[tuple[float, float]]:
        """Recent positions, oldest first (every ``trail_every_s``, at most ``trail_length``)."""
        return list(self._trail)

    def objects(self) -> tuple[WorldObject, ...]:
        """Every object at its current position (a held one where the robot is)."""
        out = list(self._objects.values())
        if self._held is not None:
            p = self.pose
            out.append(replace(self._held, position=(p.x_m, p.y_m)))
        return tuple(out)

    def world_state(self) -> dict[str, Any]:
        """JSON-ready: ``{"t", "holding", "objects": [{"name", "color", "position", ...}]}``."""
        held = self.holding
        return {
            "t": self.t_s,
            "holding": held,
            "objects": [
                {
                    "name": o.name,
                    "color": o.color,
                    "position": [o.position[0], o.position[1]],
                    "known": o.known,
                    "portable": o.portable,
                    "held": o.name == held,
                }
                for o in self.objects()
            ],
        }

    def current_world(self) -> World:
        """The world with the objects where they are now (the held one left out)."""
        return replace(self.world, objects=tuple(self._objects.values()))

    # ----- internals ----------------------------------------------------------------------

    def _halt(self) -> None:
        self._cmd = STOP
        self._v_mps = 0.0
        self._w_radps = 0.0
        self._physics.halt()

    def _step(self) -> None:
        dt = self.config.physics_dt_s
        if self.mode is DriverMode.RUNNING:
            self._v_mps, self._w_radps = limit_velocity(
                self._v_mps,
                self._w_radps,
                self._cmd.linear_mps,
                self._cmd.angular_radps,
                self._limits,
                dt,
            )
        else:
            self._v_mps = self._w_radps = 0.0
        self._physics.step(self._v_mps, self._w_radps, dt)
        self._camera.update(dt)
        self._steps += 1
        if self._steps % self._trail_every == 0:
            x, y, _ = self._physics.pose
            self._trail.append((x, y))

    def _observe(self, now_s: float) -> Observation:
        x, y, h = self._physics.pose
        heading = wrap_angle(h)
        rng = self._rng
        noise = self.config.odometry_noise_m
        if noise > 0:
            pose = Pose(x + float(rng.normal(0, noise)), y + float(rng.normal(0, noise)), heading)
        else:
            pose = Pose(x, y, heading)
        ranges = scan(x, y, heading, self._angles, self._rays, self.config, rng)
        blobs = self._camera.detect(x, y, heading, self._objects.values(), self._rays, rng)
        linear, angular = self._physics.velocity
        return Observation(
            t_s=now_s,
            pose=pose,
            linear_mps=linear,
            angular_radps=angular,
            mode=self.mode,
            ranges=ranges,
            camera_pan_rad=self._camera.pan_rad,
            blobs=blobs,
            holding=self.holding,
            fault=self.fault,
            status={
                "sim_time_s": self.t_s,
                "collisions": self._physics.collisions,
                "touching_wall": self._physics.touching,
                "gripper": self.gripper_result,
                "camera_fov_rad": self.config.camera_fov_rad,
                "camera_max_pan_rad": self.config.camera_max_pan_rad,
                "radius_m": self.config.radius_m,
            },
        )

    def _gripper(self, cmd: GripperCommand) -> None:
        if cmd.action == "hold":
            return
        if cmd.action == "release":
            if self._held is None:
                self.gripper_result = "nothing to release"
                return
            x, y, _ = self._physics.pose
            self._objects[self._held.name] = replace(self._held, position=(x, y))
            self._held = None
            self.gripper_result = "released"
            return
        if cmd.action != "grip":
            self.gripper_result = f"unknown action {cmd.action!r}"
            self.bad_commands += 1
            return
        if self._held is not None:
            same = cmd.object in (None, self._held.name)
            self.gripper_result = "gripped" if same else f"already holding {self._held.name}"
            return
        candidates = [self._objects[cmd.object]] if cmd.object in self._objects else []
        if cmd.object is None:
            candidates = list(self._objects.values())
        elif not candidates:
            self.gripper_result = f"unknown object {cmd.object!r}"
            return
        portable = [o for o in candidates if o.portable]
        if not portable:
            self.gripper_result = "not portable"
            return
        reachable = [o for o in portable if self._in_reach(o)]
        if not reachable:
            self.gripper_result = "out of reach"
            return
        x, y, _ = self._physics.pose
        best = min(reachable, key=lambda o: math.hypot(o.position[0] - x, o.position[1] - y))
        self._held = self._objects.pop(best.name)
        self.gripper_result = "gripped"

    def _in_reach(self, obj: WorldObject) -> bool:
        x, y, h = self._physics.pose
        dx, dy = obj.position[0] - x, obj.position[1] - y
        dist = math.hypot(dx, dy)
        if dist > self.config.reach_m:
            return False
        if dist <= self.config.radius_m:
            return True  # under the robot's front
        return abs(wrap_angle(math.atan2(dy, dx) - h)) <= math.pi / 2
