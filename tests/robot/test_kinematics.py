"""Unicycle kinematics and velocity limits, checked by value."""

from __future__ import annotations

import math

import pytest

from app.robot.kinematics import BaseState, DriveLimits, integrate, limit_velocity, step, wrap_angle

LIMITS = DriveLimits(
    max_speed_mps=1.0,
    max_reverse_mps=0.5,
    max_accel_mps2=1.0,
    max_decel_mps2=2.0,
    max_angular_radps=1.5,
    max_angular_accel_radps2=4.0,
)


def test_straight_line_moves_along_the_heading() -> None:
    s = integrate(BaseState(1.0, 2.0, math.pi / 2), 0.5, 0.0, 2.0)
    assert (s.x_m, s.y_m, s.heading_rad) == pytest.approx((1.0, 3.0, math.pi / 2))


def test_quarter_circle_is_an_exact_arc() -> None:
    # v = 1, w = pi/2 for 1 s: radius 2/pi, from (0,0) heading east to (r, r) heading north
    r = 2.0 / math.pi
    s = integrate(BaseState(0.0, 0.0, 0.0), 1.0, math.pi / 2, 1.0)
    assert (s.x_m, s.y_m, s.heading_rad) == pytest.approx((r, r, math.pi / 2))


def test_turning_on_the_spot_keeps_the_position() -> None:
    s = integrate(BaseState(3.0, 4.0, 3.0), 0.0, 1.0, 1.0)
    assert (s.x_m, s.y_m) == (3.0, 4.0)
    assert s.heading_rad == pytest.approx(wrap_angle(4.0))


@pytest.mark.parametrize(
    ("v0", "w0", "v_cmd", "w_cmd", "expected"),
    [
        (0.0, 0.0, 1.0, 0.0, (0.1, 0.0)),  # accelerate 1 m/s^2 for 0.1 s
        (0.95, 0.0, 3.0, 0.0, (1.0, 0.0)),  # capped at max speed
        (1.0, 0.0, 0.0, 0.0, (0.8, 0.0)),  # brakes at 2 m/s^2
        (0.0, 0.0, -2.0, 0.0, (-0.1, 0.0)),  # reverse, accelerating
        (-0.45, 0.0, -2.0, 0.0, (-0.5, 0.0)),  # capped at max reverse
        (0.0, 0.0, 0.0, 9.0, (0.0, 0.4)),  # angular acceleration 4 rad/s^2
        (0.0, 1.4, 0.0, 9.0, (0.0, 1.5)),  # capped turn rate
        (0.5, 0.5, math.nan, math.inf, (0.3, 0.1)),  # non-finite command = stop
        (0.5, 0.0, -0.5, 0.0, (0.3, 0.0)),  # reversing brakes first
        (0.1, 0.0, -0.5, 0.0, (0.0, 0.0)),  # ... to a standstill, not past it
        (0.0, 0.0, -0.5, 0.0, (-0.1, 0.0)),  # then accelerates backwards
    ],
)
def test_limit_velocity(
    v0: float, w0: float, v_cmd: float, w_cmd: float, expected: tuple[float, float]
) -> None:
    assert limit_velocity(v0, w0, v_cmd, w_cmd, LIMITS, 0.1) == pytest.approx(expected)


def test_step_ramps_then_integrates() -> None:
    s = BaseState(0.0, 0.0, 0.0)
    for _ in range(20):
        s = step(s, 1.0, 0.0, LIMITS, 0.1)
    # 1 s of ramp (0.1 .. 1.0 per step: 0.55 m) then 1 s at 1 m/s
    assert s.linear_mps == pytest.approx(1.0)
    assert s.x_m == pytest.approx(0.55 + 1.0)


def test_bad_limits_are_named() -> None:
    with pytest.raises(ValueError, match="max_accel_mps2"):
        DriveLimits(max_accel_mps2=0.0)
