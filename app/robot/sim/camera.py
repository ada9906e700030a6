"""The pan camera and its colour-blob detector.

The camera sits on the robot's centre and pans relative to the heading toward the last
:class:`CameraCommand` at a limited rate (its own actuator, so the base and the camera can be
held by different behaviors). An object gives a :class:`Blob` when its centre is inside the
field of view, within range, and the line from the camera to it crosses no wall (one
vectorised ray cast per frame, see ``rays.py``).

Apparent size: the object (a sphere of ``radius_m``) subtends ``2 atan(r / d)``; its blob size
is the share of the image that disc covers, ``(angular diameter / fov)^2``, capped at 1, so it
grows roughly with ``1 / d^2`` as the robot nears. Size and bearing carry Gaussian noise
(relative for the size), as the paper's Tests 3.2 and 3.4 show. ``image_x`` is -1 at the left
edge, 1 at the right; a positive bearing is to the left.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from app.robot.driver import Blob
from app.robot.kinematics import wrap_angle
from app.robot.sim.config import SimConfig
from app.robot.sim.rays import WallRays
from app.robot.world import WorldObject


class PanCamera:
    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self.pan_rad = 0.0
        self.target_rad = 0.0

    def command(self, pan_rad: float) -> None:
        if not math.isfinite(pan_rad):
            return
        limit = self.config.camera_max_pan_rad
        self.target_rad = max(-limit, min(limit, pan_rad))

    def update(self, dt_s: float) -> None:
        """Pan toward the target by at most the pan rate times ``dt_s``."""
        step = self.config.camera_pan_rate_radps * dt_s
        self.pan_rad += max(-step, min(step, self.target_rad - self.pan_rad))

    def detect(
        self,
        x_m: float,
        y_m: float,
        heading_rad: float,
        objects: Iterable[WorldObject],
        rays: WallRays,
        rng: np.random.Generator,
    ) -> tuple[Blob, ...]:
        cfg = self.config
        half_fov = 0.5 * cfg.camera_fov_rad
        seen: list[tuple[WorldObject, float, float, float]] = []
        for obj in objects:
            ox, oy = obj.position
            dist = math.hypot(ox - x_m, oy - y_m)
            if dist > cfg.camera_range_m or dist < 1e-6:
                continue
            bearing = wrap_angle(math.atan2(oy - y_m, ox - x_m) - heading_rad)
            off_axis = wrap_angle(bearing - self.pan_rad)
            if abs(off_axis) <= half_fov:
                seen.append((obj, dist, bearing, off_axis))
        hidden = rays.occluded(
            x_m, y_m, [o.position for o, *_ in seen], [0.5 * o.radius_m for o, *_ in seen]
        )
        blobs = []
        for (obj, dist, bearing, off_axis), behind_wall in zip(seen, hidden, strict=True):
            if behind_wall:
                continue
            angular = 2.0 * math.atan(obj.radius_m / max(dist, obj.radius_m))
            size = min(1.0, (angular / cfg.camera_fov_rad) ** 2)
            if cfg.blob_size_noise > 0:
                size = min(1.0, max(0.0, size * (1.0 + rng.normal(0.0, cfg.blob_size_noise))))
            if cfg.blob_bearing_noise_rad > 0:
                noise = float(rng.normal(0.0, cfg.blob_bearing_noise_rad))
                bearing = wrap_angle(bearing + noise)
                off_axis = wrap_angle(off_axis + noise)
            if size < cfg.blob_min_size:
                continue
            image_x = max(-1.0, min(1.0, -off_axis / half_fov))
            blobs.append(
                Blob(
                    color=obj.color,
                    size=float(size),
                    bearing_rad=float(bearing),
                    image_x=float(image_x),
                    object=obj.name,
                    distance_m=float(dist),
                )
            )
        blobs.sort(key=lambda b: -b.size)
        return tuple(blobs)
