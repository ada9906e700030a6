"""Odometry from the RMP's integrated fore/aft and yaw counters (pure, no I/O).

The RMP reports two wrapping 32-bit counters in message 0x0404: the integrated fore/aft
displacement and the integrated yaw displacement. Following the fact sheet's section 4.4,
:class:`Odometer` keeps the previous raw counts, takes the exact modular difference
(:func:`~app.robot.rmp.codec.counter_delta`), scales it per model and integrates a pose with
the *midpoint* heading. It never trusts absolute counter values: the reset on connect may fail
(a known RMP 50 problem) and the counters wrap, but deltas are always right.

A delta larger than the base could move between two frames (``max_step_m``) is a glitch or an
integrator reset arriving late: the odometer re-baselines instead of jumping, and counts it.
"""

from __future__ import annotations

import math

from app.robot.driver import Pose
from app.robot.rmp.codec import BodyDisplacement, counter_delta
from app.robot.rmp.constants import ModelConstants


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` folded into (-pi, pi]."""
    a = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


class Odometer:
    """Integrates a :class:`Pose` from successive 0x0404 counter readings."""

    def __init__(
        self,
        model: ModelConstants,
        pose: Pose | None = None,
        linear_scale: float = 1.0,
        yaw_sign: int = 1,
        max_step_m: float = 1.0,
        max_step_rad: float = math.pi / 2,
    ) -> None:
        self.model = model
        self.pose = pose or Pose(0.0, 0.0, 0.0)
        self.linear_scale = linear_scale
        self.yaw_sign = 1 if yaw_sign >= 0 else -1
        self.max_step_m = max_step_m
        self.max_step_rad = max_step_rad
        self.distance_m = 0.0
        """Path length driven (absolute fore/aft travel)."""
        self.jumps = 0
        """Readings rejected as implausible jumps (re-baselined)."""
        self._last: tuple[int, int] | None = None

    def rebaseline(self) -> None:
        """Forget the previous reading: the next one moves nothing (after a reconnect/reset)."""
        self._last = None

    def update(self, body: BodyDisplacement, integrate: bool = True) -> Pose:
        """Take one reading; with ``integrate=False`` only the baseline moves (settling)."""
        now = (body.fore_aft_counts, body.yaw_counts)
        last, self._last = self._last, now
        if last is None or not integrate:
            return self.pose
        ds_m = counter_delta(last[0], now[0]) / self.model.counts_per_m * self.linear_scale
        dyaw_rad = (
            counter_delta(last[1], now[1]) / self.model.counts_per_rev * 2.0 * math.pi
        ) * self.yaw_sign
        if abs(ds_m) > self.max_step_m or abs(dyaw_rad) > self.max_step_rad:
            self.jumps += 1
            return self.pose
        p = self.pose
        mid_rad = p.heading_rad + dyaw_rad / 2.0
        self.pose = Pose(
            p.x_m + ds_m * math.cos(mid_rad),
            p.y_m + ds_m * math.sin(mid_rad),
            wrap_angle(p.heading_rad + dyaw_rad),
        )
        self.distance_m += abs(ds_m)
        return self.pose
