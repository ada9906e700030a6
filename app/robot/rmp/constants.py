"""Numbers of the old Segway RMP protocol (RMP 50/100/200/400, CU/UI architecture).

Everything here comes from ``/work/shared/rmp-protocol.md`` (sections 1.2-1.6): CAN IDs,
command limits, configuration command IDs, status-word bits and the per-model scale factors.
The scale factors differ between the small (RMP 50/100) and the big (RMP 200/400) bases;
angles (7.8 counts per degree) and battery formulas are the same for every model.

No I/O, no state: only frozen values, so the codec, the driver and the emulator agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum, StrEnum

# --- CAN IDs (section 1.2) -------------------------------------------------------------------
MSG_BUILD_ID = 0x0400  # "MSG1": firmware build ID in slot 0; starts an 8-message cycle
MSG_ATTITUDE = 0x0401  # pitch, pitch rate, roll, roll rate
MSG_WHEEL_RATES = 0x0402  # left/right wheel velocity, yaw rate, servo frames
MSG_WHEEL_DISPLACEMENT = 0x0403  # integrated left/right wheel displacement (32 bit each)
MSG_BODY_DISPLACEMENT = 0x0404  # integrated fore/aft and yaw displacement (32 bit each)
MSG_MOTOR_TORQUE = 0x0405  # left/right motor torque
MSG_POWER = 0x0406  # operational mode, gain schedule, UI battery, powerbase battery
MSG_COMMAND_ECHO = 0x0407  # velocity and turn command as received
MSG_SHUTDOWN = 0x0412  # host -> RMP: power down; also seen from the UI when the base is off
MSG_COMMAND = 0x0413  # host -> RMP: motion + configuration command
MSG_UNKNOWN_0414 = 0x0414  # seen on the bus, meaning unknown
MSG_CU_STATUS = 0x0680  # controller mode, status word 1, status word 2
MSG_HEARTBEAT = 0x0688  # UI -> CU heartbeat (ignored)

STATUS_IDS = frozenset(range(MSG_BUILD_ID, MSG_COMMAND_ECHO + 1))
"""The eight messages of one 100 Hz status cycle."""

STATUS_PERIOD_S = 0.01
"""The CU processors refresh their data at 100 Hz (section 1.7)."""

FIRMWARE_TIMEOUT_S = 0.4
"""The RMP zeroes motion when no command arrived for about 400 ms (section 3)."""

MIN_COMMAND_PERIOD_S = 0.01
MAX_COMMAND_PERIOD_S = 0.3
"""Commands must come no faster than every 10 ms and no slower than every 300 ms."""

# --- command limits (section 1.3) ------------------------------------------------------------
MAX_VELOCITY_COUNTS = 1176
MAX_TURN_COUNTS = 1024

COUNTS_PER_DEG = 7.8
"""Pitch/roll angles and rates, yaw rate: 7.8 counts per degree (per deg/s)."""
COUNTS_PER_RAD = COUNTS_PER_DEG * 180.0 / math.pi  # 446.9071
DEFAULT_TURN_COUNTS_PER_RADPS = COUNTS_PER_RAD
"""Turn-command gain used by libsegwayrmp and Player (7.8 counts per deg/s). Uncalibrated:
the turn input is a yaw rate at low speed and a lateral acceleration at high speed."""

SCALE_FACTOR_FULL = 16
"""Velocity, acceleration and turn scale factors run 0..16 (16 = 100 %)."""
CURRENT_LIMIT_FULL = 256
"""The current limit scale factor runs 0..256 (256 = 100 %)."""

# --- battery formulas (section 1.6) ----------------------------------------------------------
UI_BATTERY_OFFSET_V = 1.4
UI_BATTERY_V_PER_COUNT = 0.0125
BASE_BATTERY_COUNTS_PER_V = 4.0

SERVO_FRAME_S = 0.01


class ConfigCommand(IntEnum):
    """Configuration command IDs carried in slot 2 of 0x0413 (section 1.5)."""

    NONE = 0
    """A plain motion command."""
    VELOCITY_SCALE = 10
    """Max velocity scale factor, parameter 0..16."""
    ACCELERATION_SCALE = 11
    """Max acceleration scale factor, parameter 0..16."""
    TURN_SCALE = 12
    """Max turn rate scale factor, parameter 0..16."""
    GAIN_SCHEDULE = 13
    """Balance controller gain schedule (:class:`GainSchedule`)."""
    CURRENT_LIMIT = 14
    """Current limit scale factor, parameter 0..256."""
    BALANCE_LOCKOUT = 15
    """0 = balancing allowed, 1 = balancing locked out."""
    OPERATIONAL_MODE = 16
    """Request an :class:`OperationalMode` (tractor, balance, power down)."""
    RESET_INTEGRATORS = 50
    """Zero the integrated displacements; parameter is a :class:`ResetMask` bitmask."""


class GainSchedule(IntEnum):
    """Balance gain schedule (0x0406 slot 1, config command 13)."""

    LIGHT = 0
    """Normal: about 20 kg near the platform."""
    TALL = 1
    """About 20 kg spread vertically."""
    HEAVY = 2
    """About 40 kg."""


class OperationalMode(IntEnum):
    """Operational mode (0x0406 slot 0, config command 16)."""

    DISABLED = 0
    """Reported when the base will not move; whether it can be requested is uncertain."""
    TRACTOR = 1
    """Drives on its wheels plus casters, no balancing."""
    BALANCE = 2
    """Balances on two wheels."""
    POWER_DOWN = 3
    """Powers the base down."""


class ResetMask(IntEnum):
    """Bits of the reset-integrators parameter (section 1.5)."""

    RIGHT_WHEEL = 0x01
    LEFT_WHEEL = 0x02
    YAW = 0x04
    FORE_AFT = 0x08
    ALL = 0x0F


# --- status words of 0x0680 (section 1.6) ----------------------------------------------------
STATUS1_BITS: dict[int, str] = {
    0x0001: "safety_shutdown_1",
    0x0004: "safety_shutdown_2",
    0x0008: "disable_response",
    0x0010: "speed_limit_4mph",
    0x0020: "speed_limit_0mph",
    0x0040: "system_integrity_fault",
    0x0080: "motors_enabled",
    0x0100: "balance_mode",
    0x0200: "yaw_transient",
    0x0400: "empty_battery_hazard",
    0x1000: "wheel_slip",
    0x2000: "motor_feedback_fault",
    0x4000: "low_battery_hazard",
}
STATUS1_MOTORS_ENABLED = 0x0080
STATUS1_FAULTS = 0x0001 | 0x0004 | 0x0040 | 0x0400
STATUS1_WARNINGS = 0x0008 | 0x0200 | 0x1000 | 0x2000 | 0x4000

_STATUS2_SIDE_BITS: dict[int, str] = {
    0x01: "pitch_limit",
    0x02: "estop_open",
    0x04: "position_error_limit",
    0x08: "max_velocity_exceeded",
    0x10: "battery_empty",
    0x20: "battery_temperature",
    0x40: "roll_limit",
    0x80: "low_bus_voltage",
}
STATUS2_BITS: dict[int, str] = {
    **{bit: f"{name}_a" for bit, name in _STATUS2_SIDE_BITS.items()},
    **{bit << 8: f"{name}_b" for bit, name in _STATUS2_SIDE_BITS.items()},
}
_STATUS2_SIDE_FAULTS = 0x01 | 0x02 | 0x04 | 0x10 | 0x20 | 0x40
STATUS2_FAULTS = _STATUS2_SIDE_FAULTS | (_STATUS2_SIDE_FAULTS << 8)
STATUS2_WARNINGS = (0x08 | 0x80) | ((0x08 | 0x80) << 8)


class RmpModel(StrEnum):
    """The old-protocol Segway RMP bases."""

    RMP50 = "rmp50"
    RMP100 = "rmp100"
    RMP200 = "rmp200"
    RMP400 = "rmp400"
    """Two RMP 200 powerbases, one link each; one driver instance drives one powerbase."""


@dataclass(frozen=True, slots=True)
class ModelConstants:
    """Scale factors of one model (section 1.6)."""

    counts_per_mps: float
    """Wheel velocities and the velocity command."""
    counts_per_m: float
    """Integrated wheel and fore/aft displacement."""
    counts_per_rev: float
    """Integrated yaw displacement."""
    counts_per_nm: float
    """Motor torque."""


_SMALL = ModelConstants(
    counts_per_mps=401, counts_per_m=40181, counts_per_rev=117031, counts_per_nm=1463
)
_BIG = ModelConstants(
    counts_per_mps=332, counts_per_m=33215, counts_per_rev=112644, counts_per_nm=1094
)


def model_constants(model: RmpModel | str) -> ModelConstants:
    """The scale factors for ``model`` ("rmp50", "rmp100", "rmp200", "rmp400")."""
    try:
        m = RmpModel(str(model).lower())
    except ValueError:
        names = ", ".join(x.value for x in RmpModel)
        raise ValueError(f"rmp model: unknown model {model!r} (expected one of {names})") from None
    return _SMALL if m in (RmpModel.RMP50, RmpModel.RMP100) else _BIG
