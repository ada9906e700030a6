"""Command shaping with a simulated clock: clamps, ramps, the watchdog, non-finite input."""

from __future__ import annotations

import math

import pytest

from app.robot.driver import STOP, DriveCommand
from app.robot.rmp.shaping import CommandShaper, ShapingLimits

LIMITS = ShapingLimits(
    max_speed_mps=1.0,
    max_angular_radps=1.0,
    max_accel_mps2=1.0,
    max_decel_mps2=2.0,
    max_angular_accel_radps2=2.0,
    command_timeout_s=0.5,
)


def run(shaper: CommandShaper, t0: float, t1: float, dt: float = 0.05) -> DriveCommand:
    out = shaper.output
    t = t0
    while t <= t1 + 1e-9:
        out = shaper.step(t)
        t += dt
    return out


def test_speed_ramps_up_at_the_acceleration_limit() -> None:
    s = CommandShaper(LIMITS)
    s.set_target(DriveCommand(1.0, 0.0), 0.0)
    s.step(0.0)
    assert s.step(0.05).linear_mps == pytest.approx(0.05)
    assert s.step(0.10).linear_mps == pytest.approx(0.10)


def test_slowing_down_uses_the_steeper_deceleration_limit() -> None:
    s = CommandShaper(LIMITS)
    s.set_target(DriveCommand(1.0, 0.0), 0.0)
    for i in range(25):
        s.set_target(DriveCommand(1.0, 0.0), i * 0.05)
        s.step(i * 0.05)
    assert s.output.linear_mps == pytest.approx(1.0)
    s.set_target(STOP, 1.25)
    assert s.step(1.25).linear_mps == pytest.approx(0.9)


def test_targets_are_clamped_to_the_speed_limits() -> None:
    s = CommandShaper(
        ShapingLimits(
            max_speed_mps=0.5, max_angular_radps=0.2, max_accel_mps2=0, max_angular_accel_radps2=0
        )
    )
    s.set_target(DriveCommand(3.0, -4.0), 0.0)
    assert s.step(0.0) == DriveCommand(0.5, -0.2)


def test_watchdog_zeroes_the_target_when_writes_stop() -> None:
    s = CommandShaper(
        ShapingLimits(
            max_accel_mps2=0, max_decel_mps2=0, max_angular_accel_radps2=0, command_timeout_s=0.5
        )
    )
    s.set_target(DriveCommand(0.8, 0.3), 0.0)
    assert s.step(0.5) == DriveCommand(0.8, 0.3)
    assert s.step(0.55) == STOP
    assert s.watchdog_trips == 1
    assert s.step(0.6) == STOP and s.watchdog_trips == 1  # one trip per silence
    s.set_target(DriveCommand(0.2, 0.0), 0.7)
    assert s.step(0.7) == DriveCommand(0.2, 0.0)


def test_nothing_moves_before_the_first_write() -> None:
    s = CommandShaper(LIMITS)
    assert run(s, 0.0, 1.0) == STOP
    assert s.watchdog_trips == 0


def test_not_allowed_forces_zero_and_the_ramp_restarts_from_zero() -> None:
    s = CommandShaper(LIMITS)
    for i in range(20):
        s.set_target(DriveCommand(1.0, 0.0), i * 0.05)
        s.step(i * 0.05)
    assert s.output.linear_mps > 0.5
    assert s.step(1.0, allowed=False) == STOP
    s.set_target(DriveCommand(1.0, 0.0), 1.05)
    assert s.step(1.05).linear_mps == pytest.approx(0.05)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_targets_become_stop(bad: float) -> None:
    s = CommandShaper(LIMITS)
    s.set_target(DriveCommand(bad, 0.1), 0.0)
    assert s.target == STOP and s.rejected == 1


def test_negative_limit_is_refused_naming_the_field() -> None:
    with pytest.raises(ValueError, match=r"^max_accel_mps2"):
        ShapingLimits(max_accel_mps2=-1.0)
