"""The pymunk world: a round dynamic body for the base and static segments for the walls.

The base is a disc of the robot's radius. Each fixed physics step the simulation hands pymunk
the (already rate-limited) unicycle velocity, v along the heading and w about its centre, as
the body's velocity update (``velocity_func``), so the contact solver corrects it before it
moves the body: contacts with the wall segments stop the disc at the
wall or make it slide along it, so the robot can never pass through a wall. Wall contacts are
counted (``collisions``) and whether the base touches a wall now is ``touching``.

``ray_fraction`` asks pymunk (``segment_query_first``, a shape filter that skips the robot)
where a single ray first meets a wall; the sensors use the vectorised casts of ``rays.py``,
which agree with it (tested), because one array expression beats one query per beam.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import pymunk

from app.robot.world import Wall

_WALL_CATEGORY = 0b01
_ROBOT_CATEGORY = 0b10
_WALL_TYPE = 1
_ROBOT_TYPE = 2
WALL_RADIUS_M = 0.02
"""Half-thickness of a wall segment in the physics (the map's walls are lines)."""


class Physics:
    def __init__(
        self, walls: Iterable[Wall], x_m: float, y_m: float, heading_rad: float, radius_m: float
    ) -> None:
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 10
        mass = 60.0
        self.body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, radius_m))
        self.body.position = (x_m, y_m)
        self.body.angle = heading_rad
        self._wanted = (0.0, 0.0)
        self.body.velocity_func = self._drive_velocity
        disc = pymunk.Circle(self.body, radius_m)
        disc.friction = 0.0
        disc.elasticity = 0.0
        disc.collision_type = _ROBOT_TYPE
        disc.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY)
        self.space.add(self.body, disc)
        segments = []
        for w in walls:
            seg = pymunk.Segment(
                self.space.static_body, (w.x0_m, w.y0_m), (w.x1_m, w.y1_m), WALL_RADIUS_M
            )
            seg.friction = 0.0
            seg.elasticity = 0.0
            seg.collision_type = _WALL_TYPE
            seg.filter = pymunk.ShapeFilter(categories=_WALL_CATEGORY)
            segments.append(seg)
        if segments:
            self.space.add(*segments)
        self._walls_only = pymunk.ShapeFilter(mask=_WALL_CATEGORY)
        self.collisions = 0
        self._contacts = 0
        self.space.on_collision(_ROBOT_TYPE, _WALL_TYPE, begin=self._begin, separate=self._end)

    def _begin(self, arbiter: Any, space: Any, data: Any) -> None:
        self.collisions += 1
        self._contacts += 1

    def _end(self, arbiter: Any, space: Any, data: Any) -> None:
        self._contacts = max(0, self._contacts - 1)

    @property
    def touching(self) -> bool:
        return self._contacts > 0

    @property
    def pose(self) -> tuple[float, float, float]:
        x, y = self.body.position
        return (float(x), float(y), float(self.body.angle))

    @property
    def velocity(self) -> tuple[float, float]:
        """Actual linear speed along the heading and turn rate (after contacts)."""
        vx, vy = self.body.velocity
        h = self.body.angle
        return (float(vx * math.cos(h) + vy * math.sin(h)), float(self.body.angular_velocity))

    def _drive_velocity(self, body: Any, gravity: Any, damping: float, dt: float) -> None:
        """pymunk's velocity update: the wheels' velocity, which the contact solver then
        corrects (chipmunk integrates positions first, then velocities, then solves)."""
        v, w = self._wanted
        h = body.angle + 0.5 * w * dt
        body.velocity = (v * math.cos(h), v * math.sin(h))
        body.angular_velocity = w

    def step(self, linear_mps: float, angular_radps: float, dt_s: float) -> None:
        """One fixed step toward the given body velocities (the wheels' set-point)."""
        self._wanted = (linear_mps, angular_radps)
        self.space.step(dt_s)

    def halt(self) -> None:
        self._wanted = (0.0, 0.0)
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0

    def ray_fraction(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> float | None:
        """Where (0..1 along the ray) the first wall is hit, or None if the ray is clear."""
        hit = self.space.segment_query_first((x0_m, y0_m), (x1_m, y1_m), 0.0, self._walls_only)
        return None if hit is None else float(hit.alpha)
