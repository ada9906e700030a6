"""Command shaping for the RMP: speed clamps, acceleration limits and a command watchdog.

Pure and clock-free like the arbiter: the driver passes ``now_s`` in. :class:`CommandShaper`
holds the *target* the runtime last wrote and the *output* actually sent; each :meth:`step`
moves the output toward the target by at most ``accel * dt`` (deceleration may be steeper),
so the base never jumps to a new speed, and starts from zero after a fault or a reconnect
(the ROS node's PR #9 bug, where a ramp started from a stale speed, cannot happen).

The watchdog is the host-side layer over the RMP's own 400 ms firmware timeout: when
:meth:`set_target` has not been called for ``command_timeout_s`` the target becomes zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from app.robot.driver import STOP, DriveCommand


@dataclass(frozen=True, slots=True)
class ShapingLimits:
    """Limits applied to every command; an acceleration of 0 means unlimited."""

    max_speed_mps: float = 1.0
    max_angular_radps: float = 1.5
    max_accel_mps2: float = 1.0
    max_decel_mps2: float = 2.0
    max_angular_accel_radps2: float = 3.0
    command_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "max_speed_mps",
            "max_angular_radps",
            "max_accel_mps2",
            "max_decel_mps2",
            "max_angular_accel_radps2",
            "command_timeout_s",
        ):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name}: {value} must be a finite number >= 0")


def _toward(current: float, target: float, up: float, down: float, dt_s: float) -> float:
    """Move ``current`` toward ``target``: speeding up by ``up``/s, slowing by ``down``/s."""
    slowing = abs(target) < abs(current) or target * current < 0
    rate = down if slowing else up
    if rate <= 0.0:
        return target
    step = rate * dt_s
    if target > current:
        return min(target, current + step)
    return max(target, current - step)


class CommandShaper:
    """Target -> clamped, ramped, watchdog-guarded output."""

    def __init__(self, limits: ShapingLimits | None = None) -> None:
        self.limits = limits or ShapingLimits()
        self.target = STOP
        self.output = STOP
        self.rejected = 0
        """Targets refused as non-finite (treated as stop)."""
        self.watchdog_trips = 0
        self._target_s: float | None = None
        self._step_s: float | None = None
        self._tripped = False

    def set_target(self, command: DriveCommand, now_s: float) -> None:
        """The command the runtime wants now (clamped to the speed limits)."""
        lim = self.limits
        v, w = command.linear_mps, command.angular_radps
        if not (math.isfinite(v) and math.isfinite(w)):
            self.rejected += 1
            v, w = 0.0, 0.0
        self.target = DriveCommand(
            max(-lim.max_speed_mps, min(lim.max_speed_mps, v)),
            max(-lim.max_angular_radps, min(lim.max_angular_radps, w)),
        )
        self._target_s = now_s
        self._tripped = False

    def watchdog_expired(self, now_s: float) -> bool:
        return self._target_s is None or now_s - self._target_s > self.limits.command_timeout_s

    def stop_now(self) -> None:
        """Zero target and output at once (emergency stop, fault, link down)."""
        self.target = STOP
        self.output = STOP

    def step(self, now_s: float, allowed: bool = True) -> DriveCommand:
        """The output to send at ``now_s``; ``allowed=False`` forces an immediate zero."""
        dt_s = 0.0 if self._step_s is None else max(0.0, min(0.3, now_s - self._step_s))
        self._step_s = now_s
        if not allowed:
            self.stop_now()
            return STOP
        target = self.target
        if self.watchdog_expired(now_s):
            if not self._tripped and self._target_s is not None:
                self.watchdog_trips += 1
            self._tripped = True
            target = STOP
        lim = self.limits
        out = self.output
        self.output = DriveCommand(
            _toward(
                out.linear_mps, target.linear_mps, lim.max_accel_mps2, lim.max_decel_mps2, dt_s
            ),
            _toward(
                out.angular_radps,
                target.angular_radps,
                lim.max_angular_accel_radps2,
                lim.max_angular_accel_radps2,
                dt_s,
            ),
        )
        return self.output
