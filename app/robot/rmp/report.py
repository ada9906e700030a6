"""What the RMP's latest status frames say, as the driver reports it: the fault list that
decides the ``FAULT`` mode and the status summary shown in ``info()`` and observations.

Pure functions of the latest decoded status of each kind (:mod:`app.robot.rmp.messages`,
keyed by type), so they are tested by value without a link.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from app.robot.rmp import codec
from app.robot.rmp.constants import OperationalMode

Latest = Mapping[type, codec.Status]


def faults(status: Latest, stop_on_motors_disabled: bool) -> tuple[str, ...]:
    """The CU's fault bits, ``motors_disabled`` (when configured) and a disabled mode."""
    out: list[str] = []
    cu = status.get(codec.CuStatus)
    if isinstance(cu, codec.CuStatus):
        out += cu.faults
        if stop_on_motors_disabled and not cu.motors_enabled:
            out.append("motors_disabled")
    power = status.get(codec.PowerStatus)
    if isinstance(power, codec.PowerStatus) and power.mode == OperationalMode.DISABLED:
        out.append("operational_mode_disabled")
    return tuple(out)


def summary(status: Latest, status_age_s: float | None) -> dict[str, Any]:
    """Mode, batteries, motors, faults and warnings, attitude, counters, the command echo."""
    out: dict[str, Any] = {}
    power = status.get(codec.PowerStatus)
    if isinstance(power, codec.PowerStatus):
        out["operational_mode"] = power.mode_name
        out["gain_schedule"] = power.gain_schedule
        out["ui_battery_v"] = round(power.ui_battery_v, 3)
        out["base_battery_v"] = round(power.base_battery_v, 2)
    cu = status.get(codec.CuStatus)
    if isinstance(cu, codec.CuStatus):
        out["motors_enabled"] = cu.motors_enabled
        out["faults"] = list(cu.faults)
        out["warnings"] = list(cu.warnings)
        out["status_words"] = [cu.word1, cu.word2]
    att = status.get(codec.Attitude)
    if isinstance(att, codec.Attitude):
        out["pitch_rad"] = round(att.pitch_rad, 4)
        out["roll_rad"] = round(att.roll_rad, 4)
    rates = status.get(codec.WheelRates)
    if isinstance(rates, codec.WheelRates):
        out["servo_frames"] = rates.servo_frames
    echo = status.get(codec.CommandEcho)
    if isinstance(echo, codec.CommandEcho):
        out["command_echo_counts"] = [echo.velocity_counts, echo.turn_counts]
    if status_age_s is not None:
        out["status_age_s"] = round(max(0.0, status_age_s), 3)
    return out
