"""The emulated RMP base itself: sans-I/O and clock-free (the wire is in :mod:`emulator`).

:class:`EmulatorCore` behaves like the RMP on the wire: :meth:`~EmulatorCore.receive` takes
a host frame, :meth:`~EmulatorCore.advance` integrates the commanded motion in 10 ms servo
cycles up to ``now_s`` and returns the status frames of those cycles (0x0400-0x0407 and
0x0680, in the order of the real trace). It honours the firmware's 400 ms command timeout,
the configuration commands (scale factors, reset integrators, operational mode) and
shutdown (0x0412: the base powers off and the UI then repeats 0x0412/0x0414, as in the
trace). Sign conventions follow the fact sheet: turn command and yaw counter CCW-positive,
reported yaw rate clockwise-positive.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from dataclasses import dataclass

from app.robot.rmp.constants import (
    COUNTS_PER_RAD,
    DEFAULT_TURN_COUNTS_PER_RADPS,
    FIRMWARE_TIMEOUT_S,
    MSG_ATTITUDE,
    MSG_BODY_DISPLACEMENT,
    MSG_BUILD_ID,
    MSG_COMMAND,
    MSG_COMMAND_ECHO,
    MSG_CU_STATUS,
    MSG_MOTOR_TORQUE,
    MSG_POWER,
    MSG_SHUTDOWN,
    MSG_UNKNOWN_0414,
    MSG_WHEEL_DISPLACEMENT,
    MSG_WHEEL_RATES,
    SCALE_FACTOR_FULL,
    STATUS1_MOTORS_ENABLED,
    STATUS_PERIOD_S,
    ConfigCommand,
    OperationalMode,
    ResetMask,
    RmpModel,
    model_constants,
)
from app.robot.rmp.types import CanFrame

_U32 = 0xFFFF_FFFF


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    model: RmpModel = RmpModel.RMP200
    turn_counts_per_radps: float = DEFAULT_TURN_COUNTS_PER_RADPS
    track_m: float = 0.54
    max_accel_mps2: float = 3.0
    """The base's own smoothing at full acceleration scale; 0 = instant."""
    max_angular_accel_radps2: float = 8.0
    command_timeout_s: float = FIRMWARE_TIMEOUT_S
    initial_counts: tuple[int, int, int, int] = (0, 0, 0, 0)
    """Fore/aft, yaw, left wheel, right wheel counters at power-up."""
    honour_reset: bool = True
    """False emulates the RMP 50 whose integrator reset sometimes does nothing."""
    wake_on_command: bool = True
    """After a shutdown, a new 0x0413 powers the base up again (pressing the power button)."""
    mode: OperationalMode = OperationalMode.TRACTOR


@dataclass(frozen=True, slots=True)
class ReceivedCommand:
    t_s: float
    velocity_counts: int
    turn_counts: int
    config: int
    parameter: int


def _pack_u32_pair(a: float, b: float) -> bytes:
    ua, ub = round(a) & _U32, round(b) & _U32
    return struct.pack(">4H", ua & 0xFFFF, ua >> 16, ub & 0xFFFF, ub >> 16)


def _s16(value: float) -> int:
    return max(-32768, min(32767, round(value)))


class EmulatorCore:
    """The RMP's behaviour on the wire, stepped by the caller's clock."""

    def __init__(self, config: EmulatorConfig | None = None, now_s: float = 0.0) -> None:
        self.config = cfg = config or EmulatorConfig()
        self.model = model_constants(cfg.model)
        self.received: deque[ReceivedCommand] = deque(maxlen=20000)
        self.shutdowns = 0
        self.powered = True
        self.streaming = True
        """False pauses the status frames (a silent base) while commands are still taken."""
        self.mode = int(cfg.mode)
        self.gain_schedule = 0
        self.balance_locked = False
        self.scales = {c: SCALE_FACTOR_FULL for c in ConfigCommand}
        self.status1 = STATUS1_MOTORS_ENABLED
        self.status2 = 0
        self.cmd_velocity_counts = 0
        self.cmd_turn_counts = 0
        self.last_command_s: float | None = None
        self.timeouts: list[tuple[float, float]] = []
        """(last command, servo cycle that zeroed the motion) for every firmware timeout."""
        self._was_active = False
        self.linear_mps = 0.0
        self.angular_radps = 0.0
        self.x_m = self.y_m = self.heading_rad = 0.0
        """The true pose (for tests)."""
        fore, yaw, left, right = cfg.initial_counts
        self._fore, self._yaw = float(fore), float(yaw)
        self._left, self._right = float(left), float(right)
        self._start_s = self._t_s = now_s
        self.cycles = 0

    # --- host -> RMP --------------------------------------------------------------------
    def receive(self, frame: CanFrame, now_s: float) -> None:
        if frame.can_id == MSG_SHUTDOWN:
            self.shutdowns += 1
            self.powered = False
            self.cmd_velocity_counts = self.cmd_turn_counts = 0
            self.linear_mps = self.angular_radps = 0.0
            return
        if frame.can_id != MSG_COMMAND:
            return
        v, t, config, parameter = struct.unpack(">hhHH", frame.data)
        self.received.append(ReceivedCommand(now_s, v, t, config, parameter))
        if not self.powered:
            if not self.config.wake_on_command:
                return
            self.powered = True
        self.cmd_velocity_counts, self.cmd_turn_counts = v, t
        self.last_command_s = now_s
        if config != ConfigCommand.NONE:
            self._configure(config, parameter)

    def _configure(self, config: int, parameter: int) -> None:
        if config in (
            ConfigCommand.VELOCITY_SCALE,
            ConfigCommand.ACCELERATION_SCALE,
            ConfigCommand.TURN_SCALE,
        ):
            self.scales[ConfigCommand(config)] = min(parameter & 0xFF, SCALE_FACTOR_FULL)
        elif config == ConfigCommand.GAIN_SCHEDULE:
            self.gain_schedule = parameter
        elif config == ConfigCommand.BALANCE_LOCKOUT:
            self.balance_locked = parameter == 1
        elif config == ConfigCommand.OPERATIONAL_MODE:
            if parameter == OperationalMode.POWER_DOWN:
                self.powered = False
            elif parameter in (OperationalMode.TRACTOR, OperationalMode.BALANCE):
                self.mode = parameter
        elif config == ConfigCommand.RESET_INTEGRATORS and self.config.honour_reset:
            if parameter & ResetMask.FORE_AFT:
                self._fore = 0.0
            if parameter & ResetMask.YAW:
                self._yaw = 0.0
            if parameter & ResetMask.LEFT_WHEEL:
                self._left = 0.0
            if parameter & ResetMask.RIGHT_WHEEL:
                self._right = 0.0

    def motion_active(self, now_s: float) -> bool:
        """True while the last command is younger than the firmware timeout."""
        last = self.last_command_s
        return self.powered and last is not None and now_s - last <= self.config.command_timeout_s

    # --- time ---------------------------------------------------------------------------
    def advance(self, now_s: float) -> list[CanFrame]:
        """Run the servo cycles up to ``now_s``; the frames of (at most) the last five."""
        out: list[CanFrame] = []
        due = math.floor((now_s - self._start_s) / STATUS_PERIOD_S + 1e-6)
        steps = due - self.cycles
        for i in range(max(0, steps)):
            self._t_s = self._start_s + (self.cycles + 1) * STATUS_PERIOD_S
            self._step(STATUS_PERIOD_S)
            if steps - i <= 5 and self.streaming:
                out += self.status_frames() if self.powered else self._off_frames()
        return out

    def _step(self, dt_s: float) -> None:
        cfg, m = self.config, self.model
        self.cycles += 1
        active = self.motion_active(self._t_s)
        if not active and self._was_active and self.powered and self.last_command_s is not None:
            self.timeouts.append((self.last_command_s, self._t_s))
        self._was_active = active
        v_scale = self.scales[ConfigCommand.VELOCITY_SCALE] / SCALE_FACTOR_FULL
        w_scale = self.scales[ConfigCommand.TURN_SCALE] / SCALE_FACTOR_FULL
        a_scale = self.scales[ConfigCommand.ACCELERATION_SCALE] / SCALE_FACTOR_FULL
        target_v = self.cmd_velocity_counts / m.counts_per_mps * v_scale if active else 0.0
        target_w = self.cmd_turn_counts / cfg.turn_counts_per_radps * w_scale if active else 0.0
        self.linear_mps = _ramp(self.linear_mps, target_v, cfg.max_accel_mps2 * a_scale, dt_s)
        self.angular_radps = _ramp(self.angular_radps, target_w, cfg.max_angular_accel_radps2, dt_s)
        v, w = self.linear_mps, self.angular_radps
        mid = self.heading_rad + w * dt_s / 2.0
        self.x_m += v * math.cos(mid) * dt_s
        self.y_m += v * math.sin(mid) * dt_s
        self.heading_rad = math.atan2(math.sin(mid + w * dt_s / 2), math.cos(mid + w * dt_s / 2))
        self._fore += v * dt_s * m.counts_per_m
        self._yaw += w * dt_s / (2.0 * math.pi) * m.counts_per_rev
        self._left += (v - w * cfg.track_m / 2.0) * dt_s * m.counts_per_m
        self._right += (v + w * cfg.track_m / 2.0) * dt_s * m.counts_per_m

    def status_frames(self) -> list[CanFrame]:
        """One cycle of status, in the order of the real trace."""
        m, cfg = self.model, self.config
        w = self.angular_radps
        left_mps = self.linear_mps - w * cfg.track_m / 2.0
        right_mps = self.linear_mps + w * cfg.track_m / 2.0
        frames = [
            (MSG_WHEEL_DISPLACEMENT, _pack_u32_pair(self._left, self._right)),
            (MSG_BODY_DISPLACEMENT, _pack_u32_pair(self._fore, self._yaw)),
            (MSG_MOTOR_TORQUE, bytes(8)),
            (MSG_POWER, struct.pack(">4H", self.mode, self.gain_schedule, 397, 304)),
            (
                MSG_COMMAND_ECHO,
                struct.pack(">hhHH", self.cmd_velocity_counts, self.cmd_turn_counts, 0, 0),
            ),
            (MSG_BUILD_ID, struct.pack(">4H", 0x07F0, 0x0504, 0x0D35, (2 * self.cycles) & 0xFFFF)),
            (MSG_ATTITUDE, bytes(8)),
            (MSG_CU_STATUS, struct.pack(">4H", 0x0005, self.status1, self.status2, 0)),
            (
                MSG_WHEEL_RATES,
                struct.pack(
                    ">hhhH",
                    _s16(left_mps * m.counts_per_mps),
                    _s16(right_mps * m.counts_per_mps),
                    _s16(-w * COUNTS_PER_RAD),  # reported clockwise-positive
                    self.cycles & 0xFFFF,
                ),
            ),
        ]
        return [CanFrame(cid, data) for cid, data in frames]

    def _off_frames(self) -> list[CanFrame]:
        if self.cycles % 10:
            return []
        return [
            CanFrame(MSG_SHUTDOWN, bytes.fromhex("00000000018E0000")),
            CanFrame(MSG_UNKNOWN_0414, bytes.fromhex("AA40000000000000")),
        ]


def _ramp(current: float, target: float, rate: float, dt_s: float) -> float:
    if rate <= 0.0:
        return target
    step = rate * dt_s
    return max(current - step, min(current + step, target))
