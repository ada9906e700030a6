"""Typed, frozen status values decoded from the RMP's messages, in SI units.

One class per message of the 100 Hz status cycle (0x0400-0x0407), plus the CU status words
(0x0680) with their fault/warning meaning, and :class:`PoweredOff` for a 0x0412 coming from
the UI (motor power off). :func:`app.robot.rmp.codec.decode` builds them; nothing here does
any arithmetic on the wire format.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.robot.rmp.constants import (
    SERVO_FRAME_S,
    STATUS1_BITS,
    STATUS1_FAULTS,
    STATUS1_MOTORS_ENABLED,
    STATUS1_WARNINGS,
    STATUS2_BITS,
    STATUS2_FAULTS,
    STATUS2_WARNINGS,
    OperationalMode,
)


@dataclass(frozen=True, slots=True)
class BuildInfo:
    """0x0400: first message of a cycle; slot 0 is the firmware build ID (Orca)."""

    build_id: int


@dataclass(frozen=True, slots=True)
class Attitude:
    """0x0401: pitch and roll (7.8 counts per degree)."""

    pitch_rad: float
    pitch_rate_radps: float
    roll_rad: float
    roll_rate_radps: float


@dataclass(frozen=True, slots=True)
class WheelRates:
    """0x0402: wheel velocities, yaw rate as reported (positive clockwise), frame counter."""

    left_mps: float
    right_mps: float
    yaw_rate_cw_radps: float
    servo_frames: int
    """A 100 Hz counter that wraps every 655.36 s."""

    @property
    def linear_mps(self) -> float:
        return (self.left_mps + self.right_mps) / 2.0

    @property
    def servo_time_s(self) -> float:
        return self.servo_frames * SERVO_FRAME_S


@dataclass(frozen=True, slots=True)
class WheelDisplacement:
    """0x0403: integrated wheel displacements; raw counts are signed 32-bit."""

    left_counts: int
    right_counts: int
    left_m: float
    right_m: float


@dataclass(frozen=True, slots=True)
class BodyDisplacement:
    """0x0404: integrated fore/aft and yaw displacement; raw counts are signed 32-bit."""

    fore_aft_counts: int
    yaw_counts: int
    fore_aft_m: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class MotorTorque:
    """0x0405: motor torques."""

    left_nm: float
    right_nm: float


@dataclass(frozen=True, slots=True)
class PowerStatus:
    """0x0406: operational mode, gain schedule and batteries."""

    mode: int
    """An :class:`OperationalMode` value when known (0 disabled, 1 tractor, 2 balance)."""
    gain_schedule: int
    ui_battery_v: float
    base_battery_v: float
    """The lower of the powerbase's sides A and B."""

    @property
    def mode_name(self) -> str:
        try:
            return OperationalMode(self.mode).name.lower()
        except ValueError:
            return f"unknown({self.mode})"


@dataclass(frozen=True, slots=True)
class CommandEcho:
    """0x0407: the command as the RMP received it."""

    velocity_counts: int
    turn_counts: int
    velocity_mps: float
    turn_norm: float
    """Turn counts / 1024 (libsegwayrmp's normalised reading; the unit is uncertain)."""


@dataclass(frozen=True, slots=True)
class CuStatus:
    """0x0680: controller mode word and the two status words, with their meaning."""

    controller_mode: int
    word1: int
    word2: int

    @property
    def motors_enabled(self) -> bool:
        return bool(self.word1 & STATUS1_MOTORS_ENABLED)

    @property
    def faults(self) -> tuple[str, ...]:
        """Conditions Orca treats as faults (shutdowns, integrity, limits, e-stop)."""
        return _names(self.word1 & STATUS1_FAULTS, STATUS1_BITS) + _names(
            self.word2 & STATUS2_FAULTS, STATUS2_BITS
        )

    @property
    def warnings(self) -> tuple[str, ...]:
        return _names(self.word1 & STATUS1_WARNINGS, STATUS1_BITS) + _names(
            self.word2 & STATUS2_WARNINGS, STATUS2_BITS
        )

    @property
    def flags(self) -> tuple[str, ...]:
        """Every bit that is set, by name."""
        return _names(self.word1, STATUS1_BITS) + _names(self.word2, STATUS2_BITS)


@dataclass(frozen=True, slots=True)
class PoweredOff:
    """0x0412 coming *from* the bus: the UI box is on but the motor power is off."""

    data: bytes


Status = (
    BuildInfo
    | Attitude
    | WheelRates
    | WheelDisplacement
    | BodyDisplacement
    | MotorTorque
    | PowerStatus
    | CommandEcho
    | CuStatus
    | PoweredOff
)


def _names(bits: int, table: dict[int, str]) -> tuple[str, ...]:
    return tuple(name for bit, name in table.items() if bits & bit)
