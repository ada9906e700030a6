"""Clocks: the robot's time in seconds and its mapping to wall-clock (UTC) instants.

The runtime never calls ``time.time()`` in decision logic: it asks a :class:`Clock`. A
:class:`SimulatedClock` moves one control period per cycle (:meth:`Clock.tick`), so tests step
the loop without sleeping and a served simulation's robot time is exactly ``cycles * period``
(paced ``speed`` times faster than real time); a :class:`RealClock` reads ``time.monotonic()``.
Both map robot seconds to UTC through an ``epoch`` and the ``speed``: ``to_wall(t) = epoch +
t / speed``, so every ISO time shown is a real instant whatever the speed (with ``--speed 20``
a task due in 120 robot seconds is due 6 wall seconds from now). Absolute deadlines are stored
as ISO strings, so a restart maps them onto its new clock.
"""

from __future__ import annotations

import math
import time
from datetime import UTC, datetime, timedelta
from typing import Protocol


class Clock(Protocol):
    epoch: datetime  # the UTC instant of robot time 0
    speed: float  # robot seconds per wall second

    def now(self) -> float: ...

    def tick(self, period_s: float) -> None:
        """One control period has run (a simulated clock advances; a real one ignores it)."""

    def resume(self, t_s: float) -> None:
        """Go on from robot time ``t_s`` after a restart, never backwards; the epoch moves so
        that the present wall instant stays where it was (ISO times keep their meaning)."""


class SimulatedClock:
    """Robot time that only moves when told to."""

    def __init__(self, epoch: datetime | None = None, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError(f"speed must be positive, got {speed!r}")
        self.epoch = epoch or datetime.now(UTC)
        self.speed = speed
        self._t_s = 0.0

    def now(self) -> float:
        return self._t_s

    def tick(self, period_s: float) -> None:
        # rounded to the nanosecond: n ticks of 0.05 s are exactly 0.05 n, not a float sum
        self._t_s = round(self._t_s + period_s, 9)

    def resume(self, t_s: float) -> None:
        if t_s > self._t_s:
            wall = to_wall(self, self._t_s)
            self._t_s = t_s
            self.epoch = wall - timedelta(seconds=t_s / self.speed)


class RealClock:
    """Robot time from the monotonic clock, ``speed`` times faster than real time."""

    def __init__(self, epoch: datetime | None = None, speed: float = 1.0) -> None:
        self.epoch = epoch or datetime.now(UTC)
        self.speed = speed
        self._m0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._m0) * self.speed

    def tick(self, period_s: float) -> None:
        return None

    def resume(self, t_s: float) -> None:
        if t_s > self.now():
            wall = to_wall(self, self.now())
            self._m0 = time.monotonic() - t_s / self.speed
            self.epoch = wall - timedelta(seconds=t_s / self.speed)


def to_wall(clock: Clock, t_s: float) -> datetime:
    return clock.epoch + timedelta(seconds=t_s / clock.speed)


def from_wall(clock: Clock, at: datetime) -> float:
    """The robot time of wall instant ``at`` (naive times are read as UTC)."""
    return (parse_iso(at) - clock.epoch).total_seconds() * clock.speed


def iso(at: datetime) -> str:
    """ISO 8601 in UTC with a ``Z`` and millisecond precision."""
    return at.astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def parse_iso(text: str | datetime) -> datetime:
    """An ISO 8601 text (or a datetime) as an aware datetime; naive ones are UTC."""
    at = datetime.fromisoformat(text) if isinstance(text, str) else text
    return at if at.tzinfo is not None else at.replace(tzinfo=UTC)


def wall_now() -> datetime:
    """The real UTC now (for the epoch and for ``/time``; never for decisions)."""
    return datetime.now(UTC)


def pacing(
    period_s: float, speed: float, min_tick_s: float, max_batch_cycles: int
) -> tuple[int, float]:
    """(cycles per tick, wall seconds per tick): with ``speed`` > 1 a tick runs several
    cycles (at most ``max_batch_cycles``) so that ticks stay ``min_tick_s`` apart."""
    wall_period_s = period_s / speed
    per_tick = 1
    if wall_period_s < min_tick_s:
        per_tick = min(max_batch_cycles, math.ceil(min_tick_s / wall_period_s))
    return per_tick, per_tick * wall_period_s


class Pacer:
    """Absolute-deadline pacing (ros2_control's ``next += period``): no drift, counted overruns.

    ``start(now)`` sets the first deadline; ``after_tick(now)`` advances it by exactly one tick
    and returns how long to sleep. A tick that ends past its next deadline is an overrun (sleep
    0); one more than a whole tick behind resynchronises to ``now`` instead of running a burst
    of catch-up ticks.
    """

    def __init__(self, tick_s: float) -> None:
        if not tick_s > 0:
            raise ValueError(f"tick_s must be positive, got {tick_s!r}")
        self.tick_s = tick_s
        self.deadline = 0.0
        self.overruns = 0
        self.resyncs = 0

    def start(self, now: float) -> None:
        self.deadline = now

    def lateness(self, now: float) -> float:
        """How late a wake-up at ``now`` is against its deadline (the jitter sample)."""
        return max(0.0, now - self.deadline)

    def after_tick(self, now: float) -> float:
        self.deadline += self.tick_s
        delay = self.deadline - now
        if delay >= 0:
            return delay
        self.overruns += 1
        if delay < -self.tick_s:
            self.resyncs += 1
            self.deadline = now
        return 0.0
