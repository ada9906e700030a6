"""`RmpDriver`: the :class:`~app.robot.driver.RobotDriver` for an old-protocol Segway RMP.

The runtime's ``write()`` only sets a *target*; the driver's own sender task transmits the
current command at a steady rate (20 Hz by default, inside the RMP's 10-300 ms window) with
drift-free scheduling, because the RMP zeroes its motion after ~400 ms without commands.
Between target and wire sit the pure :class:`~app.robot.rmp.shaping.CommandShaper` (speed
clamps, acceleration limits, a host-side command watchdog) and the turn calibration (counts
per rad/s and sign, which the fact sheet says must be calibrated per robot).

A receiver task reads status frames, keeps the latest of each kind, integrates odometry from
the 0x0404 counters (:class:`~app.robot.rmp.odometry.Odometer`, wrap-safe) and watches the
link. Modes (``DriverMode``):

* ``DISCONNECTED``: the port/bus is closed or no status arrived for ``status_timeout_s``;
  zero motion is sent wherever the link is still open, and the driver keeps reconnecting.
* ``FAULT``: a fault bit in the 0x0680 status words, motors disabled, or mode "disabled";
  zero motion until the condition clears (the ramp then restarts from zero).
* ``RUNNING``: commands are applied. ``STOPPED`` after :meth:`close`.

Every connection (and every reconnection after the port/bus failed or a silence longer than
``resume_window_s``) resets the integrators and lets the counters settle (``reset_settle_s``)
before odometry integrates and motion is allowed; after a short silence the driver resumes
with its odometry baseline, so motion during the gap is not lost. ``close()`` sends zero
motion, then (``power_off_on_close``) the 0x0412 shutdown.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

from app.robot.driver import (
    DRIVE,
    STOP,
    Command,
    DriveCommand,
    DriverMode,
    Observation,
    Pose,
)
from app.robot.rmp import codec, report
from app.robot.rmp.config import RmpConfig
from app.robot.rmp.constants import (
    MAX_TURN_COUNTS,
    MAX_VELOCITY_COUNTS,
    MIN_COMMAND_PERIOD_S,
    ConfigCommand,
    model_constants,
)
from app.robot.rmp.odometry import Odometer
from app.robot.rmp.shaping import CommandShaper
from app.robot.rmp.transport import LinkError, Transport
from app.robot.rmp.types import CanFrame

log = logging.getLogger(__name__)

__all__ = ["RmpConfig", "RmpDriver"]

_MIN_GAP_S = MIN_COMMAND_PERIOD_S * 1.05


class RmpDriver:
    """Drive a Segway RMP through a :class:`~app.robot.rmp.transport.Transport`."""

    def __init__(
        self,
        transport: Transport,
        config: RmpConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
        pose: Pose | None = None,
    ) -> None:
        self.transport = transport
        self.config = cfg = config or RmpConfig()
        self.clock = clock
        self.model = model_constants(cfg.model)
        self.shaper = CommandShaper(cfg.limits)
        self.odometer = Odometer(
            self.model, pose, linear_scale=cfg.linear_odom_scale, yaw_sign=cfg.yaw_sign
        )
        self.status: dict[type, codec.Status] = {}
        self.frames_sent = 0
        self.frames_received = 0
        self.connections = 0
        self.link_losses = 0
        self.resumes = 0
        self.stops = 0
        self.last_error: str | None = None
        self.send_times: deque[float] = deque(maxlen=64)
        self.last_sent: CanFrame | None = None
        self._closed = False
        self._started = False
        self._link_up = False  # status frames are fresh
        self._needs_reset = True  # next link-up resets the integrators
        self._lost_at_s: float | None = None
        self._last_status_s: float | None = None
        self._settle_until_s = math.inf
        self._pending: deque[CanFrame] = deque()
        self._faults: tuple[str, ...] = ()
        self._power_off_seen = False
        self._ready = asyncio.Event()
        self._send_lock = asyncio.Lock()
        self._tasks: list[asyncio.Task[None]] = []

    # --- RobotDriver --------------------------------------------------------------------
    @property
    def name(self) -> str:
        return f"rmp-{self.transport.kind}"

    @property
    def resources(self) -> frozenset[str]:
        return frozenset({DRIVE})

    @property
    def mode(self) -> DriverMode:
        if self._closed:
            return DriverMode.STOPPED
        if not self.transport.is_open or not self._link_up:
            return DriverMode.DISCONNECTED
        if self._faults:
            return DriverMode.FAULT
        return DriverMode.RUNNING

    @property
    def fault(self) -> str | None:
        if self._closed:
            return None
        if not self.transport.is_open:
            return f"link down: {self.last_error or 'not connected'}"
        if not self._link_up:
            if self._power_off_seen:
                return "powerbase is off (0x0412 from the UI)"
            return f"no status from the RMP for more than {self.config.status_timeout_s:g} s"
        return ", ".join(self._faults) or None

    async def start(self) -> None:
        if self._started:
            return
        self._started = True
        self._closed = False
        self._tasks = [
            asyncio.create_task(self._receive_loop(), name="rmp-receive"),
            asyncio.create_task(self._send_loop(), name="rmp-send"),
        ]
        with contextlib.suppress(TimeoutError):  # asyncio.timeout: no lost cancellations
            async with asyncio.timeout(self.config.connect_timeout_s):
                await self._ready.wait()

    async def read(self, now_s: float) -> Observation:
        mode = self.mode
        live = mode is not DriverMode.DISCONNECTED and mode is not DriverMode.STOPPED
        rates = self.status.get(codec.WheelRates)
        linear = angular = 0.0
        if live and isinstance(rates, codec.WheelRates):
            linear = rates.linear_mps * self.config.linear_odom_scale
            angular = -rates.yaw_rate_cw_radps * self.config.yaw_sign
        return Observation(
            t_s=now_s,
            pose=self.odometer.pose,
            linear_mps=linear,
            angular_radps=angular,
            mode=mode,
            fault=self.fault,
            status=self._status_summary(),
        )

    async def write(self, commands: Mapping[str, Command | None], now_s: float) -> None:
        drive = commands.get(DRIVE)
        target = drive if isinstance(drive, DriveCommand) else STOP
        self.shaper.set_target(target, self.clock())

    async def stop(self) -> None:
        """Zero the target and the ramp at once and send zero motion now (does not latch)."""
        self.shaper.stop_now()
        self.shaper.set_target(STOP, self.clock())
        try:
            if self.transport.is_open:
                await self._send(codec.encode_motion(0, 0))
        except Exception as exc:  # must not raise; the sender repeats the zero anyway
            self.last_error = f"stop: {exc}"
        finally:
            self.stops += 1  # completed stops

    async def close(self) -> None:
        if self._closed:
            return
        try:
            tasks, self._tasks = self._tasks, []
            for t in tasks:
                t.cancel()
            # gather, not suppress(CancelledError): a cancellation of close() itself must pass
            await asyncio.gather(*tasks, return_exceptions=True)
            self.shaper.stop_now()
            if self.transport.is_open:
                period = 1.0 / self.config.send_rate_hz
                for _ in range(3):
                    await self._send(codec.encode_motion(0, 0))
                    await asyncio.sleep(min(period, 0.05))
                if self.config.power_off_on_close:
                    await self._send(codec.shutdown())
        except Exception as exc:
            self.last_error = f"close: {exc}"
        finally:
            self._closed = True
            self._started = False
            with contextlib.suppress(Exception):
                await self.transport.close()

    def info(self) -> dict[str, Any]:
        t = self.transport
        stats = t.stats()
        periods = [b - a for a, b in zip(self.send_times, list(self.send_times)[1:], strict=False)]
        return {
            "name": self.name,
            "model": self.config.model.value,
            "transport": t.kind,
            "port" if t.kind == "serial" else "channel": t.description,
            "mode": self.mode.value,
            "fault": self.fault,
            "frames_sent": self.frames_sent,
            "frames_received": self.frames_received,
            "frames_bad": stats.get("bad_frames", 0),
            "bytes_skipped": stats.get("skipped_bytes", 0),
            "send_rate_hz": self.config.send_rate_hz,
            "send_period_ms_max": round(max(periods) * 1000.0, 2) if periods else None,
            "connections": self.connections,
            "link_losses": self.link_losses,
            "resumes": self.resumes,
            "stops": self.stops,
            "watchdog_trips": self.shaper.watchdog_trips,
            "odometry_jumps": self.odometer.jumps,
            "last_error": self.last_error,
            "last_status": self._status_summary(),
        }

    # --- internals ----------------------------------------------------------------------
    def _status_summary(self) -> dict[str, Any]:
        last = self._last_status_s
        return report.summary(self.status, None if last is None else self.clock() - last)

    async def _send(self, frame: CanFrame) -> None:
        """Send one frame, never sooner than 10 ms after the previous one (the RMP's rule)."""
        async with self._send_lock:
            if self.send_times:
                wait_s = self.send_times[-1] + _MIN_GAP_S - self.clock()
                if wait_s > 0:
                    await asyncio.sleep(wait_s)
            await self.transport.send(frame)
            self.frames_sent += 1
            self.last_sent = frame
            self.send_times.append(self.clock())

    def _counts(self, cmd: DriveCommand) -> tuple[int, int]:
        cfg = self.config
        v = cmd.linear_mps * self.model.counts_per_mps / (cfg.velocity_scale or 1.0)
        t = cmd.angular_radps * cfg.turn_counts_per_radps * cfg.turn_sign
        return (
            codec.clamp_counts(v, MAX_VELOCITY_COUNTS),
            codec.clamp_counts(t, MAX_TURN_COUNTS),
        )

    def _on_link_up(self, now_s: float) -> None:
        self._link_up = True
        self._power_off_seen = False
        lost = self._lost_at_s
        if (
            not self._needs_reset
            and lost is not None
            and now_s - lost <= self.config.resume_window_s
        ):
            # A short silence (a stalled host, a busy bus): same base, same counters. Keep
            # the odometry baseline so motion during the gap is integrated, skip the reset.
            self.resumes += 1
            log.info("RMP status resumed on %s", self.transport.description)
            return
        self._needs_reset = False
        self.connections += 1
        self.odometer.rebaseline()
        self.shaper.stop_now()
        self._pending = deque(self.config.setup_frames())
        self._settle_until_s = math.inf  # set when the reset is actually sent
        log.info("RMP link up on %s", self.transport.description)

    def _on_link_lost(self, reason: str, link_failed: bool = False) -> None:
        """Status went stale (``link_failed=False``) or the port/bus failed (``True``)."""
        if self._link_up:
            self.link_losses += 1
            self._lost_at_s = self.clock()
            log.warning("RMP link lost on %s: %s", self.transport.description, reason)
        if link_failed:
            self._needs_reset = True
        self._link_up = False
        self._ready.clear()
        self.shaper.stop_now()

    def handle_frame(self, frame: CanFrame, now_s: float) -> None:
        """Take one frame from the RMP (the receive task calls this; tests may too)."""
        status = codec.decode(frame, self.model)
        if status is None:
            return
        if isinstance(status, codec.PoweredOff):
            self._power_off_seen = True
            return
        self.frames_received += 1
        self._last_status_s = now_s
        if not self._link_up:
            self._on_link_up(now_s)
        self.status[type(status)] = status
        if isinstance(status, codec.BodyDisplacement):
            self.odometer.update(status, integrate=now_s >= self._settle_until_s)
        elif isinstance(status, codec.CuStatus | codec.PowerStatus):
            self._faults = report.faults(self.status, self.config.stop_on_motors_disabled)

    async def _receive_loop(self) -> None:
        cfg = self.config
        while True:
            if not self.transport.is_open:
                try:
                    await self.transport.open()
                    self.last_error = None
                except LinkError as exc:
                    self.last_error = str(exc)
                    await asyncio.sleep(cfg.reconnect_interval_s)
                    continue
            try:
                frames = await self.transport.receive()
            except LinkError as exc:
                self.last_error = str(exc)
                self._on_link_lost(str(exc), link_failed=True)
                with contextlib.suppress(Exception):
                    await self.transport.close()
                await asyncio.sleep(cfg.reconnect_interval_s)
                continue
            now = self.clock()
            for f in frames:
                self.handle_frame(f, now)

    async def _send_loop(self) -> None:
        period = 1.0 / self.config.send_rate_hz
        next_s = self.clock()
        while True:
            try:
                await self.tick(self.clock())
            except LinkError as exc:
                self.last_error = str(exc)
                self._on_link_lost(str(exc), link_failed=True)
                with contextlib.suppress(Exception):
                    await self.transport.close()
            except Exception as exc:  # never let the keep-alive die
                self.last_error = f"send loop: {exc!r}"
                log.exception("RMP send loop error")
            next_s += period
            now = self.clock()
            if next_s < now - period:
                next_s = now  # fell behind (a stalled loop): resume the rhythm, no burst
            await asyncio.sleep(max(0.0, next_s - now))

    async def tick(self, now_s: float) -> None:
        """One keep-alive: check the link, shape the command, send it (or a pending config).

        The send task calls this at ``send_rate_hz``; tests may call it with a simulated clock.
        """
        cfg = self.config
        last = self._last_status_s
        if self._link_up and (last is None or now_s - last > cfg.status_timeout_s):
            self._on_link_lost(f"no status for {cfg.status_timeout_s:g} s")
        settling = bool(self._pending) or now_s < self._settle_until_s
        allowed = self.mode is DriverMode.RUNNING and not settling
        cmd = self.shaper.step(now_s, allowed=allowed)
        if not self.transport.is_open:
            return
        v, t = self._counts(cmd)
        if self._pending and self._link_up:
            cfg_frame = self._pending.popleft()
            await self._send(cfg_frame)
            if cfg_frame.data[4:6] == bytes((0, ConfigCommand.RESET_INTEGRATORS)):
                self._settle_until_s = now_s + cfg.reset_settle_s
            return
        await self._send(codec.encode_motion(v, t))
        if self._link_up and not settling and self.mode is DriverMode.RUNNING:
            self._ready.set()
