"""The control loop on its own thread, with its own asyncio loop and pacer.

:class:`LoopThread` is the ros2_control controller manager's shape: read -> update -> write,
then sleep until the next absolute deadline (``next += period``: no drift). Its event loop
waits in ``select(2)``, whose timeout is in microseconds (``epoll``'s whole milliseconds,
rounded up, made every wake-up 0-1 ms late), and it asks for ``SCHED_FIFO`` where allowed.
The :class:`Watchdog` is a thread of its own, so a cycle stuck in a driver call still lets
its stop through (a loop stuck for good leaves the robot to its own command timeout).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import os
import selectors
import sys
import threading
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from app.runtime.commands import Command
from app.runtime.control import ControlLoop
from app.runtime.errors import Unavailable
from app.runtime.pacer import Pacer
from app.runtime.state import CycleState

log = logging.getLogger("abbra.runtime")

START_TIMEOUT_S = 60.0
T = TypeVar("T")


class LoopThread:
    """Runs a :class:`ControlLoop` (start, paced cycles, shutdown) on a thread of its own."""

    def __init__(
        self, control: ControlLoop, companion: Callable[[], Coroutine[Any, Any, None]] | None = None
    ) -> None:
        """``companion``: a coroutine run beside the cycles on the loop's event loop (the
        loop process's link to the web server); when it returns, the loop stops."""
        self.control = control
        self._companion = companion
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stop = asyncio.Event()  # bound to the loop thread's event loop when first awaited
        self._error: BaseException | None = None
        self.watchdog: Watchdog | None = None

    @property
    def state(self) -> CycleState:
        return self.control.state

    def start(self) -> None:
        """Start the thread; returns once the loop has started (store open, tasks restored)
        or raises what stopped it."""
        self._switch = sys.getswitchinterval()  # given back by stop
        sys.setswitchinterval(self.control.settings.switch_interval_s)
        self._thread = threading.Thread(target=self._main, name="abbra-loop", daemon=True)
        self._thread.start()
        if not self._ready.wait(START_TIMEOUT_S):
            raise RuntimeError("the control loop did not start")
        if self._error is not None:
            raise self._error

    def stop(self, timeout_s: float = 30.0) -> None:
        """Stop pacing, shut the loop down (zero velocity last) and join the thread."""
        if self.watchdog is not None:
            self.watchdog.stop()
        if self._loop is not None:
            with contextlib.suppress(RuntimeError):  # the loop already ended
                self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout_s)
            sys.setswitchinterval(self._switch)

    def join(self) -> None:
        """Wait until the thread has ended (its loop shut down)."""
        if self._thread is not None:
            self._thread.join()

    async def call(self, cmd: Command) -> Any:
        """Hand ``cmd`` to the loop thread and wait for its answer (on the caller's loop).

        A caller that gives up does not cancel the command: it still completes there."""
        return await asyncio.shield(self.run(lambda: self.control.call(cmd)))

    async def run(self, fn: Callable[[], Coroutine[Any, Any, T]]) -> T:
        """Run the coroutine ``fn()`` on the loop thread's event loop (between cycles); await
        it here."""
        loop = self._loop
        if loop is None or self._stop.is_set():
            raise Unavailable("the control loop is not running")
        return await asyncio.wrap_future(asyncio.run_coroutine_threadsafe(fn(), loop))

    # -- the thread --------------------------------------------------------------------
    def _main(self) -> None:
        realtime(self.control.settings.loop_priority)
        self._loop = loop = fine_event_loop()
        try:
            loop.run_until_complete(self._life())
        except BaseException as exc:
            self._error = exc
            log.exception("the control loop thread ended")
        finally:
            self._ready.set()
            loop.close()

    async def _life(self) -> None:
        control = self.control
        await control.start()
        self.watchdog = Watchdog(control, asyncio.get_running_loop())
        self.watchdog.start()
        companion: asyncio.Task[None] | None = None
        if self._companion is not None:  # its first step runs before any caller's
            companion = asyncio.create_task(self._companion())
            companion.add_done_callback(lambda _: self._stop.set())
        self._ready.set()
        control.running = True
        try:
            await self._pace()
        finally:
            control.running = False
            if companion is not None:
                companion.cancel()
            await control.shutdown()

    async def _pace(self) -> None:
        """Cycles until stopped: read -> update -> write, then sleep to the next absolute
        deadline (commands are answered while it sleeps)."""
        control, stop = self.control, self._stop
        per_tick, pacer, mono = control.per_tick, Pacer(control.tick_s), control.monotonic
        pacer.start(mono())
        while not stop.is_set():
            control.metrics.wake(pacer.lateness(mono()))
            for _ in range(per_tick):
                try:
                    await control.step()
                except Exception as exc:  # a bug in the shell must not end the loop
                    log.exception("control cycle failed")
                    await control.crashed(exc)
            overruns = pacer.overruns
            delay = pacer.after_tick(mono())
            control.next_wake = pacer.deadline
            if pacer.overruns > overruns:
                control.metrics.overrun()
            if delay > 0:
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(delay):
                        await stop.wait()


def fine_event_loop() -> asyncio.AbstractEventLoop:
    """An event loop on ``select(2)`` (microsecond timeouts); asyncio's default when its
    wake-up pipe is beyond ``select``'s reach (a process with 1,024 files open)."""
    selector = selectors.SelectSelector()
    loop = asyncio.SelectorEventLoop(selector)
    try:
        selector.select(0)
    except ValueError:
        loop.close()
        return asyncio.new_event_loop()
    return loop


def realtime(priority: int) -> None:
    """Give the calling thread ``SCHED_FIFO`` at ``priority`` (Linux, with permission; 0:
    no), so a busy machine does not delay its wake-ups."""
    setter = getattr(os, "sched_setscheduler", None)
    if priority > 0 and setter is not None:
        try:
            setter(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            log.info("loop thread: ordinary scheduling (SCHED_FIFO refused: %s)", exc)


class Watchdog(threading.Thread):
    """A thread that stops the robot when the loop stops completing cycles: ``limit_s``
    wall seconds without one fault the loop and stop the driver (until cycles resume)."""

    def __init__(self, control: ControlLoop, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__(name="abbra-watchdog", daemon=True)
        self.control = control
        self.loop = loop
        settings = control.settings
        self.limit_s = max(settings.watchdog_periods * control.tick_s, settings.watchdog_min_s)
        self._tripped_at = -1  # the cycle count it last stopped the robot at
        self._halt = threading.Event()
        self._pending: concurrent.futures.Future[None] | None = None

    def stop(self) -> None:
        self._halt.set()
        self.join(5.0)

    def stalled_s(self) -> float:
        return self.control.monotonic() - self.control.last_cycle_mono

    def check(self) -> bool:
        """Whether the loop has stalled past the limit and not yet been stopped for it
        (before its first cycle it has commanded nothing, so there is nothing to stop)."""
        cycles = self.control.cycles
        return self.stalled_s() > self.limit_s and cycles > 0 and cycles != self._tripped_at

    async def trip(self) -> None:
        """On the loop's event loop: stop the robot for the stall, unless a cycle completed
        before this could run."""
        stalled_s = self.stalled_s()
        if stalled_s > self.limit_s:
            self._tripped_at = self.control.cycles
            self.control.metrics.watchdog_trips.inc()
            await self.control.stop_for(f"watchdog: no control cycle for {stalled_s:.3f} s")

    def run(self) -> None:
        while not self._halt.wait(self.limit_s / 4):
            pending = self._pending
            if pending is not None and not pending.done():
                continue  # the last stop has not run yet: the loop thread is stuck
            if self.check():
                try:
                    self._pending = asyncio.run_coroutine_threadsafe(self.trip(), self.loop)
                except RuntimeError:
                    return  # the loop has closed
