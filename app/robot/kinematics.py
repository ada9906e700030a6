"""Differential-drive (unicycle) kinematics as pure functions: ``(state, velocity, dt) -> state``.

A two-wheeled base like the Segway RMP moves along its heading at ``linear_mps`` while turning
at ``angular_radps``; it cannot slide sideways. Over a step ``dt_s`` with constant velocities
the exact motion is a circular arc (a straight line when not turning), which
:func:`integrate` computes in closed form. :func:`limit_velocity` applies the base's speed and
acceleration limits to a commanded velocity, the way a motor controller ramps towards its
set-point. Both are pure, so they are tested by value and reused by the simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_angle(angle_rad: float) -> float:
    """The same angle in (-pi, pi]."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


@dataclass(frozen=True, slots=True)
class BaseState:
    """Pose and body velocities of a differential-drive base."""

    x_m: float
    y_m: float
    heading_rad: float
    linear_mps: float = 0.0
    angular_radps: float = 0.0


@dataclass(frozen=True, slots=True)
class DriveLimits:
    """What the base can do; all positive."""

    max_speed_mps: float = 1.0
    max_reverse_mps: float = 0.5
    max_accel_mps2: float = 1.0
    max_decel_mps2: float = 2.0
    max_angular_radps: float = 1.5
    max_angular_accel_radps2: float = 4.0

    def __post_init__(self) -> None:
        for name in (
            "max_speed_mps",
            "max_reverse_mps",
            "max_accel_mps2",
            "max_decel_mps2",
            "max_angular_radps",
            "max_angular_accel_radps2",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


def _ramp(current: float, target: float, up: float, down: float) -> float:
    """Move ``current`` toward ``target`` by at most ``up`` when speeding up, ``down`` else.

    Reversing brakes to a standstill first (never past zero in the same step).
    """
    if current * target < 0.0:  # opposite directions: brake toward zero
        return current - max(-down, min(down, current)) if abs(current) > down else 0.0
    step = up if abs(target) > abs(current) else down
    return current + max(-step, min(step, target - current))


def limit_velocity(
    linear_mps: float,
    angular_radps: float,
    target_linear_mps: float,
    target_angular_radps: float,
    limits: DriveLimits,
    dt_s: float,
) -> tuple[float, float]:
    """The velocities after ``dt_s`` of ramping from the current ones toward the targets.

    The targets are first clamped to the speed limits (forward, reverse, turn rate); then
    each velocity moves toward its target by at most acceleration x ``dt_s`` (deceleration,
    which brakes harder, when slowing down). Non-finite targets count as zero (stop).
    """
    if not math.isfinite(target_linear_mps):
        target_linear_mps = 0.0
    if not math.isfinite(target_angular_radps):
        target_angular_radps = 0.0
    v_target = max(-limits.max_reverse_mps, min(limits.max_speed_mps, target_linear_mps))
    w_max = limits.max_angular_radps
    w_target = max(-w_max, min(w_max, target_angular_radps))
    v = _ramp(linear_mps, v_target, limits.max_accel_mps2 * dt_s, limits.max_decel_mps2 * dt_s)
    w_step = limits.max_angular_accel_radps2 * dt_s
    w = _ramp(angular_radps, w_target, w_step, w_step)
    return v, w


def integrate(state: BaseState, linear_mps: float, angular_radps: float, dt_s: float) -> BaseState:
    """The state after moving at constant velocities for ``dt_s`` (exact arc)."""
    h0 = state.heading_rad
    h1 = h0 + angular_radps * dt_s
    if abs(angular_radps * dt_s) < 1e-9:
        dx = linear_mps * dt_s * math.cos(h0 + 0.5 * angular_radps * dt_s)
        dy = linear_mps * dt_s * math.sin(h0 + 0.5 * angular_radps * dt_s)
    else:
        radius = linear_mps / angular_radps
        dx = radius * (math.sin(h1) - math.sin(h0))
        dy = -radius * (math.cos(h1) - math.cos(h0))
    return BaseState(state.x_m + dx, state.y_m + dy, wrap_angle(h1), linear_mps, angular_radps)


def step(
    state: BaseState,
    target_linear_mps: float,
    target_angular_radps: float,
    limits: DriveLimits,
    dt_s: float,
) -> BaseState:
    """Ramp the velocities toward the command within the limits, then integrate."""
    v, w = limit_velocity(
        state.linear_mps, state.angular_radps, target_linear_mps, target_angular_radps, limits, dt_s
    )
    return integrate(state, v, w, dt_s)
