"""Settings of the simulated robot: base limits, camera, range sensor, gripper, noise, seed.

One frozen dataclass so a scenario file or the service settings can build it field by field,
and so two runs with equal configs (and equal commands) are identical: every random draw comes
from one ``numpy`` Generator seeded with :attr:`SimConfig.seed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from app.robot.kinematics import DriveLimits


@dataclass(frozen=True, slots=True)
class SimConfig:
    seed: int = 0
    # base (a Segway RMP-like two-wheeler, ~0.6 m wide)
    radius_m: float = 0.3
    max_speed_mps: float = 1.0
    max_reverse_mps: float = 0.5
    max_accel_mps2: float = 1.0
    max_decel_mps2: float = 2.0
    max_angular_radps: float = 1.5
    max_angular_accel_radps2: float = 4.0
    physics_dt_s: float = 0.01
    """Fixed physics step; ``advance(now_s)`` integrates whole steps up to ``now_s``."""
    odometry_noise_m: float = 0.0
    """Standard deviation of the reported position around the true one (0 = exact)."""
    # pan camera with a colour-blob detector
    camera_fov_rad: float = math.radians(60.0)
    camera_max_pan_rad: float = math.radians(120.0)
    camera_pan_rate_radps: float = math.radians(90.0)
    camera_range_m: float = 10.0
    blob_size_noise: float = 0.05
    """Relative standard deviation of a blob's size (0.05 = 5 %)."""
    blob_bearing_noise_rad: float = math.radians(1.0)
    blob_min_size: float = 0.0002
    """Blobs smaller than this (far away) are not reported."""
    # range sensor: a fan of beams around the robot, measured from the robot's centre
    range_beams: int = 24
    range_fov_rad: float = 2 * math.pi
    range_max_m: float = 5.0
    range_noise_m: float = 0.01
    # gripper
    reach_m: float = 0.6
    """An object can be gripped when its centre is this close to the robot's centre (and
    not behind it)."""
    # bookkeeping
    trail_every_s: float = 0.2
    trail_length: int = 1500

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "seed":
                if isinstance(value, bool) or not isinstance(value, int):
                    raise ValueError(f"seed must be an integer, got {value!r}")
                continue
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            zero_ok = (
                f.name.endswith("noise_m")
                or f.name.endswith("noise")
                or (f.name in ("blob_bearing_noise_rad", "blob_min_size"))
            )
            if value < 0 or (value == 0 and not zero_ok):
                raise ValueError(f"{f.name} must be {'>= 0' if zero_ok else '> 0'}, got {value!r}")
        if not 0 < self.camera_fov_rad < math.pi:
            raise ValueError(f"camera_fov_rad must be in (0, pi), got {self.camera_fov_rad!r}")
        if self.range_beams < 1:
            raise ValueError(f"range_beams must be at least 1, got {self.range_beams!r}")
        if self.physics_dt_s > 0.05:
            raise ValueError(f"physics_dt_s must be at most 0.05 s, got {self.physics_dt_s!r}")

    @property
    def limits(self) -> DriveLimits:
        return DriveLimits(
            max_speed_mps=self.max_speed_mps,
            max_reverse_mps=self.max_reverse_mps,
            max_accel_mps2=self.max_accel_mps2,
            max_decel_mps2=self.max_decel_mps2,
            max_angular_radps=self.max_angular_radps,
            max_angular_accel_radps2=self.max_angular_accel_radps2,
        )
