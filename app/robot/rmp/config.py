"""`RmpConfig`: everything tunable about the RMP driver, validated, with safe defaults.

Rates and timeouts (the RMP wants a command every 10-300 ms), the shaping limits, the turn
calibration (counts per rad/s and sign: uncalibrated in every source), odometry signs and
scale, and the optional on-connect configuration of the base (scale factors, current limit,
gain schedule, balance lockout, operational mode) followed by the integrator reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from app.robot.rmp import codec
from app.robot.rmp.constants import (
    DEFAULT_TURN_COUNTS_PER_RADPS,
    MAX_COMMAND_PERIOD_S,
    MIN_COMMAND_PERIOD_S,
    ConfigCommand,
    GainSchedule,
    OperationalMode,
    RmpModel,
)
from app.robot.rmp.shaping import ShapingLimits
from app.robot.rmp.types import CanFrame


@dataclass(frozen=True, slots=True)
class RmpConfig:
    """Everything tunable about the driver; defaults are safe for a first run."""

    model: RmpModel = RmpModel.RMP200
    send_rate_hz: float = 20.0
    limits: ShapingLimits = field(default_factory=ShapingLimits)
    status_timeout_s: float = 0.3
    reconnect_interval_s: float = 0.5
    resume_window_s: float = 2.0
    """Status back within this after a silence: same base, keep odometry, no reset. Longer
    (or after the port/bus failed): reconnect fully (the base may have been power-cycled)."""
    connect_timeout_s: float = 2.0
    reset_settle_s: float = 0.25
    turn_counts_per_radps: float = DEFAULT_TURN_COUNTS_PER_RADPS
    turn_sign: int = 1
    yaw_sign: int = 1
    """Sign of the integrated yaw counter (and of the negated yaw rate) in odometry."""
    linear_odom_scale: float = 1.0
    """Multiply fore/aft odometry (the ROS driver uses 2.0 for some RMP 50s)."""
    velocity_scale: float | None = None
    """The RMP's max velocity scale (0..1), sent on connect and compensated in commands."""
    acceleration_scale: float | None = None
    turn_scale: float | None = None
    current_limit: float | None = None
    gain_schedule: GainSchedule | None = None
    operational_mode: OperationalMode | None = None
    balance_lockout: bool | None = None
    stop_on_motors_disabled: bool = True
    power_off_on_close: bool = True

    def __post_init__(self) -> None:
        if not math.isfinite(self.send_rate_hz) or self.send_rate_hz <= 0:
            raise ValueError(f"send_rate_hz: {self.send_rate_hz} must be > 0")
        period = 1.0 / self.send_rate_hz
        if not MIN_COMMAND_PERIOD_S <= period <= MAX_COMMAND_PERIOD_S:
            raise ValueError(
                f"send_rate_hz: {self.send_rate_hz} Hz is outside the RMP's 10-300 ms window "
                "(3.4-100 Hz)"
            )
        if self.turn_sign not in (1, -1) or self.yaw_sign not in (1, -1):
            raise ValueError("turn_sign: must be 1 or -1 (and yaw_sign too)")
        if not math.isfinite(self.turn_counts_per_radps) or self.turn_counts_per_radps <= 0:
            raise ValueError(f"turn_scale: {self.turn_counts_per_radps} must be > 0 counts/(rad/s)")
        if self.velocity_scale is not None and not 0.0 < self.velocity_scale <= 1.0:
            raise ValueError(f"velocity_scale: {self.velocity_scale} must be in (0, 1]")
        for name in (
            "status_timeout_s",
            "reconnect_interval_s",
            "reset_settle_s",
            "resume_window_s",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0")

    def setup_frames(self) -> list[CanFrame]:
        """Configuration sent on every connection, before the integrator reset."""
        out: list[CanFrame] = []
        for command, value in (
            (ConfigCommand.VELOCITY_SCALE, self.velocity_scale),
            (ConfigCommand.ACCELERATION_SCALE, self.acceleration_scale),
            (ConfigCommand.TURN_SCALE, self.turn_scale),
        ):
            if value is not None:
                out.append(codec.set_scale(command, value))
        if self.current_limit is not None:
            out.append(codec.set_current_limit(self.current_limit))
        if self.gain_schedule is not None:
            out.append(codec.set_gain_schedule(self.gain_schedule))
        if self.balance_lockout is not None:
            out.append(codec.set_balance_lockout(self.balance_lockout))
        if self.operational_mode is not None:
            out.append(codec.set_operational_mode(self.operational_mode))
        out.append(codec.reset_integrators())
        return out
