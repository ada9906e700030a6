"""Sans-I/O codec for the old Segway RMP protocol: commands to frames, frames to status.

Like h11, this module never touches a port or a clock. It turns *intentions* (drive at this
many counts, set the gain schedule, shut down) into 8-byte CAN frames, and CAN frames coming
back from the RMP into typed, frozen status values in SI units. The USB framing (18-byte
messages with a checksum) lives in :mod:`app.robot.rmp.framing` and is re-exported here, so
``codec`` is the one import a transport or a test needs.

Wire facts (``rmp-protocol.md`` section 1): the 8 data bytes are four big-endian 16-bit
"slots"; a 32-bit value takes two slots with the *low* word first; counters are 32-bit and
wrap, so displacement deltas are taken modulo 2**32 (:func:`counter_delta`).

Sign conventions as reported by the firmware (verify on your robot): the turn command is
positive to the left (CCW); the yaw *rate* in 0x0402 is positive clockwise; the integrated yaw
counter in 0x0404 is used unnegated (CCW-positive) by Player and Orca.
"""

from __future__ import annotations

import math
import struct

from app.robot.rmp.constants import (
    BASE_BATTERY_COUNTS_PER_V,
    COUNTS_PER_DEG,
    COUNTS_PER_RAD,
    CURRENT_LIMIT_FULL,
    MAX_TURN_COUNTS,
    MAX_VELOCITY_COUNTS,
    MSG_ATTITUDE,
    MSG_BODY_DISPLACEMENT,
    MSG_BUILD_ID,
    MSG_COMMAND,
    MSG_COMMAND_ECHO,
    MSG_CU_STATUS,
    MSG_MOTOR_TORQUE,
    MSG_POWER,
    MSG_SHUTDOWN,
    MSG_WHEEL_DISPLACEMENT,
    MSG_WHEEL_RATES,
    SCALE_FACTOR_FULL,
    UI_BATTERY_OFFSET_V,
    UI_BATTERY_V_PER_COUNT,
    ConfigCommand,
    GainSchedule,
    ModelConstants,
    OperationalMode,
    ResetMask,
)
from app.robot.rmp.framing import (  # re-exported: the codec is the one import
    CHANNEL_A,
    CHANNEL_B,
    FRAME_LEN,
    FramingStats,
    UsbDecoder,
    checksum,
    encode_usb_from_rmp,
    encode_usb_to_rmp,
)
from app.robot.rmp.messages import (
    Attitude,
    BodyDisplacement,
    BuildInfo,
    CommandEcho,
    CuStatus,
    MotorTorque,
    PoweredOff,
    PowerStatus,
    Status,
    WheelDisplacement,
    WheelRates,
)
from app.robot.rmp.types import CanFrame

__all__ = [
    "CHANNEL_A",
    "CHANNEL_B",
    "FRAME_LEN",
    "Attitude",
    "BodyDisplacement",
    "BuildInfo",
    "CanFrame",
    "CommandEcho",
    "CuStatus",
    "FramingStats",
    "MotorTorque",
    "PowerStatus",
    "PoweredOff",
    "Status",
    "UsbDecoder",
    "WheelDisplacement",
    "WheelRates",
    "checksum",
    "clamp_counts",
    "counter_delta",
    "decode",
    "encode_config",
    "encode_motion",
    "encode_usb_from_rmp",
    "encode_usb_to_rmp",
    "int32",
    "reset_integrators",
    "set_balance_lockout",
    "set_current_limit",
    "set_gain_schedule",
    "set_operational_mode",
    "set_scale",
    "shutdown",
    "uint32",
]

_U32 = 1 << 32


# --- helpers on slots and counters -----------------------------------------------------------
def _slots(data: bytes) -> tuple[int, int, int, int]:
    """The four unsigned big-endian 16-bit slots of an 8-byte payload."""
    a, b, c, d = struct.unpack(">4H", data)
    return a, b, c, d


def _s16(value: int) -> int:
    return value - 0x10000 if value & 0x8000 else value


def uint32(low_slot: int, high_slot: int) -> int:
    """A 32-bit counter from two slots, low word first (section 1.1)."""
    return ((high_slot & 0xFFFF) << 16) | (low_slot & 0xFFFF)


def int32(value: int) -> int:
    """The signed reading of a 32-bit counter."""
    value &= _U32 - 1
    return value - _U32 if value & 0x8000_0000 else value


def counter_delta(before: int, after: int) -> int:
    """Counts moved from ``before`` to ``after`` on a wrapping 32-bit counter.

    The exact modular difference in [-2**31, 2**31): crossing 0xFFFFFFFF -> 0 forward is +1,
    not -4294967295 (Player's ``Diff`` is off by one there). Works on signed or unsigned input.
    """
    return ((after - before + (1 << 31)) % _U32) - (1 << 31)


def clamp_counts(value: float, limit: int) -> int:
    """Round ``value`` to an int in [-limit, limit]; NaN becomes 0 (never a wild command)."""
    if math.isnan(value):
        return 0
    return int(max(-limit, min(limit, round(value))))


# --- encoding (host -> RMP) ------------------------------------------------------------------
def encode_motion(velocity_counts: float, turn_counts: float) -> CanFrame:
    """A 0x0413 motion command, velocity clamped to ±1176 and turn to ±1024 counts."""
    v = clamp_counts(velocity_counts, MAX_VELOCITY_COUNTS)
    t = clamp_counts(turn_counts, MAX_TURN_COUNTS)
    return CanFrame(MSG_COMMAND, struct.pack(">hhHH", v, t, ConfigCommand.NONE, 0))


def encode_config(
    command: ConfigCommand, parameter: int, velocity_counts: int = 0, turn_counts: int = 0
) -> CanFrame:
    """A 0x0413 configuration command: slot 2 = ID, slot 3 = parameter (uint16).

    For parameters below 256 this is byte 6 = 0, byte 7 = value, the form libsegwayrmp
    tested on hardware; the 16-bit slot also carries the current limit's full-scale 256 as
    Orca does. Slots 0-1 may carry the current motion (Player) so a configuration message
    does not zero the motion for one cycle; the default is zero (libsegwayrmp).
    """
    if not 0 <= parameter <= 0xFFFF:
        raise ValueError(f"parameter: {parameter} is outside 0..65535 for {command.name}")
    v = clamp_counts(velocity_counts, MAX_VELOCITY_COUNTS)
    t = clamp_counts(turn_counts, MAX_TURN_COUNTS)
    return CanFrame(MSG_COMMAND, struct.pack(">hhHH", v, t, int(command), parameter))


def set_scale(command: ConfigCommand, scale: float) -> CanFrame:
    """Velocity, acceleration or turn scale factor, ``scale`` in 0..1 (sent as 0..16)."""
    allowed = (
        ConfigCommand.VELOCITY_SCALE,
        ConfigCommand.ACCELERATION_SCALE,
        ConfigCommand.TURN_SCALE,
    )
    if command not in allowed:
        raise ValueError(f"command: {command.name} is not a 0..16 scale factor")
    if not 0.0 <= scale <= 1.0:
        raise ValueError(f"scale: {scale} is outside 0..1")
    return encode_config(command, math.floor(scale * SCALE_FACTOR_FULL))


def set_current_limit(scale: float) -> CanFrame:
    """Current limit scale factor, ``scale`` in 0..1 (sent as 0..256 in the 16-bit slot)."""
    if not 0.0 <= scale <= 1.0:
        raise ValueError(f"current_limit: {scale} is outside 0..1")
    return encode_config(ConfigCommand.CURRENT_LIMIT, math.floor(scale * CURRENT_LIMIT_FULL))


def set_gain_schedule(schedule: GainSchedule) -> CanFrame:
    return encode_config(ConfigCommand.GAIN_SCHEDULE, int(GainSchedule(schedule)))


def set_balance_lockout(locked: bool) -> CanFrame:
    """``locked=True`` forbids balancing (parameter 1)."""
    return encode_config(ConfigCommand.BALANCE_LOCKOUT, 1 if locked else 0)


def set_operational_mode(mode: OperationalMode) -> CanFrame:
    mode = OperationalMode(mode)
    if mode is OperationalMode.DISABLED:
        raise ValueError("mode: DISABLED cannot be requested (tractor, balance or power down)")
    return encode_config(ConfigCommand.OPERATIONAL_MODE, int(mode))


def reset_integrators(mask: int = ResetMask.ALL) -> CanFrame:
    """Zero the integrated displacements selected by ``mask`` (0x0F = all four)."""
    if not 0 < mask <= ResetMask.ALL:
        raise ValueError(f"mask: {mask:#x} is outside 0x01..0x0F")
    return encode_config(ConfigCommand.RESET_INTEGRATORS, mask)


def shutdown() -> CanFrame:
    """The 0x0412 shutdown command (all data zero): the base powers down."""
    return CanFrame(MSG_SHUTDOWN, bytes(8))


# --- decoding (RMP -> host) ------------------------------------------------------------------
def decode(frame: CanFrame, model: ModelConstants) -> Status | None:
    """The typed status carried by ``frame``, or ``None`` for IDs that carry none we use.

    ``None`` covers the heartbeat 0x0688, 0x0414 and anything unknown; it never raises on a
    well-formed 8-byte frame.
    """
    if len(frame.data) != 8:
        return None
    s0, s1, s2, s3 = _slots(frame.data)
    cid = frame.can_id
    if cid == MSG_ATTITUDE:
        return Attitude(
            pitch_rad=_s16(s0) / COUNTS_PER_RAD,
            pitch_rate_radps=_s16(s1) / COUNTS_PER_RAD,
            roll_rad=_s16(s2) / COUNTS_PER_RAD,
            roll_rate_radps=_s16(s3) / COUNTS_PER_RAD,
        )
    if cid == MSG_WHEEL_RATES:
        return WheelRates(
            left_mps=_s16(s0) / model.counts_per_mps,
            right_mps=_s16(s1) / model.counts_per_mps,
            yaw_rate_cw_radps=_s16(s2) / COUNTS_PER_RAD,
            servo_frames=s3,
        )
    if cid == MSG_WHEEL_DISPLACEMENT:
        left, right = int32(uint32(s0, s1)), int32(uint32(s2, s3))
        return WheelDisplacement(left, right, left / model.counts_per_m, right / model.counts_per_m)
    if cid == MSG_BODY_DISPLACEMENT:
        fore, yaw = int32(uint32(s0, s1)), int32(uint32(s2, s3))
        return BodyDisplacement(
            fore, yaw, fore / model.counts_per_m, yaw / model.counts_per_rev * 2.0 * math.pi
        )
    if cid == MSG_MOTOR_TORQUE:
        return MotorTorque(_s16(s0) / model.counts_per_nm, _s16(s1) / model.counts_per_nm)
    if cid == MSG_POWER:
        return PowerStatus(
            mode=s0,
            gain_schedule=s1,
            ui_battery_v=UI_BATTERY_OFFSET_V + UI_BATTERY_V_PER_COUNT * s2,
            base_battery_v=s3 / BASE_BATTERY_COUNTS_PER_V,
        )
    if cid == MSG_COMMAND_ECHO:
        v, t = _s16(s0), _s16(s1)
        return CommandEcho(v, t, v / model.counts_per_mps, t / MAX_TURN_COUNTS)
    if cid == MSG_CU_STATUS:
        return CuStatus(controller_mode=s0, word1=s1, word2=s2)
    if cid == MSG_BUILD_ID:
        return BuildInfo(build_id=s0)
    if cid == MSG_SHUTDOWN:
        return PoweredOff(frame.data)
    return None


def degrees(counts: int) -> float:
    """Angle counts to degrees (7.8 counts per degree), for logs and tests."""
    return counts / COUNTS_PER_DEG
