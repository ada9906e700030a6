"""The range sensor: a fan of beams cast against the walls from the robot's centre.

Beam ``i`` points at ``angles_rad[i]`` relative to the heading (evenly spread over
``range_fov_rad``, centred on straight ahead); its reading is the distance to the first wall
along it, or ``range_max_m`` when nothing is that close, plus Gaussian noise. Readings are
measured from the robot's centre, so a wall touching the base reads about ``radius_m``.
"""

from __future__ import annotations

import math

import numpy as np

from app.robot.driver import RangeScan
from app.robot.sim.config import SimConfig
from app.robot.sim.rays import WallRays


def beam_angles(config: SimConfig) -> tuple[float, ...]:
    n = config.range_beams
    fov = config.range_fov_rad
    if fov >= 2 * math.pi - 1e-9:
        return tuple(-math.pi + (i + 0.5) * (2 * math.pi / n) for i in range(n))
    if n == 1:
        return (0.0,)
    return tuple(-0.5 * fov + i * fov / (n - 1) for i in range(n))


def scan(
    x_m: float,
    y_m: float,
    heading_rad: float,
    angles_rad: tuple[float, ...],
    rays: WallRays,
    config: SimConfig,
    rng: np.random.Generator,
) -> RangeScan:
    max_m = config.range_max_m
    ranges = rays.cast(x_m, y_m, np.add(angles_rad, heading_rad), max_m)
    if config.range_noise_m > 0:
        hit = ranges < max_m
        ranges[hit] += rng.normal(0.0, config.range_noise_m, size=int(hit.sum()))
        np.clip(ranges, 0.0, max_m, out=ranges)
    return RangeScan(angles_rad=angles_rad, ranges_m=tuple(ranges.tolist()), max_range_m=max_m)
