"""The runtime: the imperative shell around the pure arbiter (ros2_control style).

One control cycle (:meth:`Runtime.step_once`), at robot time ``now``:

1. apply the queued API operations (new tasks, cancellations) at the cycle boundary, so a
   task accepted during the last period bids in this very cycle;
2. ``obs = driver.read(now)``; ``snap = library.snapshot(obs, now)``;
3. ``res = arbiter.step(snap, now)`` (a behavior that raises fails its own task there);
4. ``driver.write(commands)``, or zero velocity when estopped or faulted;
5. record task events (registry, store, stream) and publish auction/robot/metrics messages.

:meth:`Runtime.run` repeats cycles at a fixed period against absolute deadlines
(``next += tick``, never ``sleep(period)``), so the loop does not drift; when ``speed`` > 1 a
tick runs several cycles. A separate :meth:`Runtime.watchdog` task stops the robot when no
cycle completed within ``watchdog_periods`` periods. Tests call :meth:`run_cycles` on a
:class:`~app.runtime.clock.SimulatedClock` and never sleep.

Bidding: the drive mutex runs the paper's auction until a task bids ``plus`` (its request or
the server's ``bidding`` setting); from then on it carries the library's ABBRA-plus rule
(:meth:`Runtime.use_plus`), which leaves the levels of ``paper`` bids as they were.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from app.arbiter import Arbiter, StepResult
from app.arbiter.goal import Goal, LatePolicy
from app.robot.driver import DRIVE, STOP, DriverMode, Observation, RobotDriver
from app.robot.world import World
from app.runtime.clock import Clock, Pacer, iso, to_wall
from app.runtime.collector import CollectorSchedule
from app.runtime.desk import Op, TaskDesk
from app.runtime.feeder import Schedule
from app.runtime.hub import Hub
from app.runtime.metrics import LoopMetrics
from app.runtime.ports import BehaviorLibrary
from app.runtime.views import Views
from app.settings import Settings
from app.store import Store

log = logging.getLogger("abbra.runtime")

PLAN_ROOM_S = 0.025
"""A path-field sweep (about 5-15 ms of CPU that no other coroutine can interrupt) starts only
with at least this long before the loop's next wake-up."""


class Runtime:
    """Owns the driver, the arbiter, the task registry, the hub and the store writes."""

    def __init__(
        self,
        *,
        driver: RobotDriver,
        library: BehaviorLibrary,
        world: World,
        settings: Settings,
        clock: Clock,
        store: Store,
        metrics: LoopMetrics | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.driver = driver
        self.library = library
        self.world = world
        self.settings = settings
        self.clock = clock
        self.store = store
        self.metrics = metrics or LoopMetrics()
        self.monotonic = monotonic
        self.resources = sorted(driver.resources)
        self.arbiter = Arbiter(self.resources)
        self.hub = Hub(settings.stream_queue, on_drop=self.metrics.stream_dropped.inc)
        self._inbox: deque[Op] = deque()
        self.desk = TaskDesk(
            clock=clock,
            library=library,
            store=store,
            metrics=self.metrics,
            hub=self.hub,
            settings=settings,
            resources=self.resources,
            inbox=self._inbox,
        )
        self.desk.make_room = self._room_to_plan
        self.tasks = self.desk.tasks
        self.submit = self.desk.submit
        self.cancel = self.desk.cancel
        self.views = Views(self)
        self.period_s = settings.period_s

        self.estopped = False
        self.fault: str | None = None
        self._stopped_sent = False
        self.watchdog_tripped = False
        self.cycles = 0
        self.last_obs: Observation | None = None
        self.last_snap: Any = None
        self.last_result: StepResult | None = None
        self.last_cycle_mono = monotonic()
        self.trail: deque[tuple[float, float]] = deque(maxlen=300)
        self.seen_objects: set[str] = set()
        self.standing: dict[str, Goal] = {}
        self._next_stream = 0.0
        self._stream_turn = False
        self._next_metrics = 0.0
        self._cycle_done = asyncio.Event()
        self.next_wake_mono: float | None = None
        """When :meth:`run` will next wake (monotonic seconds); ``None`` when not running."""
        self.tick_s = max(self.period_s / settings.speed, settings.min_tick_s)
        """Wall seconds between the loop's wake-ups."""
        self.schedule: Schedule | None = None
        """Tasks to request on a timetable (``--scenario``); fed by the lifespan."""
        self.scenario_name = ""
        self.started = False
        self.running = False
        self.plus_rule: Any = None
        """The drive mutex's ABBRA-plus rule, once a task bids ``plus``."""
        self._plus_unavailable = False
        if settings.bidding == "plus":
            self.use_plus()

    # -- lifecycle ----------------------------------------------------------------------
    @property
    def mode(self) -> str:
        if self.estopped:
            return "estopped"
        if self.fault is not None:
            return "fault"
        return "running"

    @property
    def now(self) -> float:
        return self.clock.now()

    async def start(self) -> None:
        """Open the store, restore unfinished tasks, start the driver, take a first reading."""
        await asyncio.to_thread(self.store.open)
        await self.driver.start()
        for goal in self.library.standing_goals():
            self.standing[goal.id] = goal
            self.arbiter.add(goal)
        now = self.now
        try:
            self.last_obs = await self.driver.read(now)
            self.last_snap = self.desk.last_snap = self.library.snapshot(self.last_obs, now)
        except Exception as exc:
            self.fault = f"start: {type(exc).__name__}: {exc}"
        await self.desk.restore(now)
        self.started = True

    async def shutdown(self) -> None:
        """Zero velocity as the last command, close the driver, flush the store."""
        now = self.now
        with contextlib.suppress(Exception):
            await self.driver.write(self._zero_commands(), now)
        try:
            await self.driver.stop()
        finally:
            await self.driver.close()
            if self.store is not None and self.started:
                self.store.set_meta_nowait("stopped_at", iso(to_wall(self.clock, now)))
                await asyncio.to_thread(self.store.close)
            self.started = False

    # -- API operations (queued for the next cycle boundary) ----------------------------
    async def estop(self) -> None:
        """Engage the emergency stop: zero velocity now and every cycle until released."""
        self.estopped = True
        self.metrics.estopped.set(1)
        await self._safe_stop()
        self.hub.publish(self.views.robot_message())

    def release(self) -> None:
        """Let the auctions drive the robot again (from the next cycle)."""
        self.estopped = False
        self.metrics.estopped.set(0)
        self.hub.publish(self.views.robot_message())

    # -- the cycle ----------------------------------------------------------------------
    async def step_once(self) -> StepResult | None:
        """One control cycle at the clock's ``now``; then the clock ticks one period."""
        t0 = time.perf_counter()
        now = self.now
        self._drain_inbox()
        result: StepResult | None = None
        fault: str | None = None
        obs: Observation | None = None
        try:
            obs = await self.driver.read(now)
        except Exception as exc:
            fault = f"driver read: {type(exc).__name__}: {exc}"
        if obs is not None:
            self.last_obs = obs
            self._note_pose(obs)
            if obs.mode in (DriverMode.FAULT, DriverMode.DISCONNECTED) or obs.fault:
                fault = f"driver: {obs.fault or obs.mode.value}"
            try:
                self.last_snap = self.desk.last_snap = self.library.snapshot(obs, now)
                result = self.arbiter.step(self.last_snap, now)
            except Exception as exc:
                fault = fault or f"cycle: {type(exc).__name__}: {exc}"
        self.fault = fault
        if fault is not None:
            self.metrics.driver_faults.inc()
        running = self.mode == "running" and result is not None
        commands = dict(result.commands) if running and result is not None else None
        try:
            await self.driver.write(commands or self._zero_commands(), now)
        except Exception as exc:
            self.fault = f"driver write: {type(exc).__name__}: {exc}"
            running = False
        if not running and not self._stopped_sent:
            await self._safe_stop()
        self._stopped_sent = not running
        if result is not None:
            self.last_result = result
            self.desk.record_events(result, now)
            gone = self.arbiter.remove_finished()
            self._renew_standing(gone)
            self.desk.refresh_estimates(self.arbiter.unfinished(), now)
        self.cycles += 1
        self.metrics.cycle(time.perf_counter() - t0)
        self.last_cycle_mono = self.monotonic()
        self.watchdog_tripped = False
        self.clock.tick(self.period_s)
        self._publish_periodic(now)
        done, self._cycle_done = self._cycle_done, asyncio.Event()
        done.set()
        return result

    async def next_cycle(self) -> None:
        """Wait until the next control cycle has completed."""
        await self._cycle_done.wait()

    async def run_cycles(self, n: int) -> list[StepResult | None]:
        """Run ``n`` cycles back to back (tests and headless use; no sleeping)."""
        out = []
        for _ in range(n):
            out.append(await self.step_once())
        return out

    async def run(self) -> None:
        """Cycles at a fixed period against absolute deadlines, until cancelled."""
        wall_period_s = self.period_s / self.settings.speed
        per_tick = 1
        if wall_period_s < self.settings.min_tick_s:
            per_tick = min(
                self.settings.max_batch_cycles, math.ceil(self.settings.min_tick_s / wall_period_s)
            )
        pacer = Pacer(per_tick * wall_period_s)
        self.tick_s = pacer.tick_s
        # Coarse-then-fine sleep: the event loop wakes us a little early (other callbacks may
        # delay that wake-up), then a short blocking sleep lands on the deadline itself.
        fine_s = min(self.settings.fine_sleep_s, 0.1 * pacer.tick_s)
        self.running = True
        collector = CollectorSchedule()
        collector.take_over()
        pacer.start(self.monotonic())
        try:
            while True:
                self.metrics.wake(pacer.lateness(self.monotonic()))
                for _ in range(per_tick):
                    try:
                        await self.step_once()
                    except Exception as exc:  # a bug in the shell must not end the loop
                        log.exception("control cycle failed")
                        self.fault = f"loop: {type(exc).__name__}: {exc}"
                        self.clock.tick(self.period_s)
                        await self._safe_stop()
                t_gc = time.perf_counter()
                generation = collector.after_cycle()  # the next wake-up is a whole tick away
                if generation is not None:
                    self.metrics.gc_seconds.labels(str(generation)).observe(
                        time.perf_counter() - t_gc
                    )
                overruns = pacer.overruns
                delay = pacer.after_tick(self.monotonic())
                if pacer.overruns > overruns:
                    self.metrics.overrun()
                self.next_wake_mono = pacer.deadline
                await asyncio.sleep(max(0.0, delay - fine_s))
                left_s = pacer.deadline - self.monotonic()
                if 0.0 < left_s <= fine_s:
                    time.sleep(left_s)
                elif left_s > fine_s:  # woke early (timer rounding): sleep the rest coarsely
                    await asyncio.sleep(left_s)
        finally:
            collector.give_back()
            self.running = False
            self.next_wake_mono = None

    async def clear_of_the_loop(self, quiet_s: float) -> None:
        """Return at once, or, when the loop's next wake-up is less than ``quiet_s`` away,
        once that cycle has run.

        Work that shares the event loop with the control loop (request handling, stream
        sends) awaits this before it starts, so the wake-up is never queued behind a burst of
        it: only work already under way runs in the quiet window. A loop that is not running
        on its own (tests stepping cycles by hand) or is overdue never holds anyone.
        """
        wake = self.next_wake_mono
        if wake is None:
            return
        left_s = wake - self.monotonic()
        if not 0.0 < left_s < quiet_s:
            return
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(left_s + self.tick_s):
                await self.next_cycle()

    async def _room_to_plan(self) -> None:
        """Wait until the next wake-up is far enough away for a path-field sweep."""
        await self.clear_of_the_loop(min(PLAN_ROOM_S, 0.6 * self.tick_s))

    def watchdog_limit_s(self) -> float:
        """Wall seconds without a completed cycle after which the watchdog stops the robot."""
        return max(self.settings.watchdog_periods * self.tick_s, self.settings.watchdog_min_s)

    def watchdog_check(self) -> bool:
        """Whether the loop has stalled past the watchdog limit (and not yet been stopped)."""
        stalled_s = self.monotonic() - self.last_cycle_mono
        return stalled_s > self.watchdog_limit_s() and not self.watchdog_tripped

    async def watchdog(self) -> None:
        """Stop the robot when no cycle completed within the limit; runs until cancelled."""
        interval_s = self.watchdog_limit_s() / 4
        while True:
            await asyncio.sleep(interval_s)
            if self.watchdog_check():
                await self.trip_watchdog()

    async def trip_watchdog(self) -> None:
        self.watchdog_tripped = True
        self.metrics.watchdog_trips.inc()
        stalled_s = self.monotonic() - self.last_cycle_mono
        self.fault = f"watchdog: no control cycle for {stalled_s:.3f} s"
        await self._safe_stop()

    # -- internals ----------------------------------------------------------------------
    def _zero_commands(self) -> dict[str, Any]:
        commands: dict[str, Any] = dict.fromkeys(self.resources)
        if DRIVE in commands:
            commands[DRIVE] = STOP
        return commands

    async def _safe_stop(self) -> None:
        # asyncio.timeout, not wait_for: on 3.11 wait_for can swallow a cancellation that
        # lands just as stop() finishes, and the loop task would then never end.
        with contextlib.suppress(Exception):
            async with asyncio.timeout(1.0):
                await self.driver.stop()

    def _renew_standing(self, gone: list[str]) -> None:
        """A standing goal (safe-avoid) that ended (its behavior raised) is added afresh."""
        ended = [g for g in gone if g in self.standing]
        if not ended:
            return
        for goal in self.library.standing_goals():
            if goal.id in ended:
                log.warning("standing goal %s ended; adding it again", goal.id)
                self.standing[goal.id] = goal
                self.arbiter.add(goal)

    def _drain_inbox(self) -> None:
        while self._inbox:
            op, arg = self._inbox.popleft()
            if op == "add":
                record = self.tasks.active(arg.id)
                if record is not None and record.spec.bidding == "plus":
                    self.use_plus()
                try:
                    self.arbiter.add(arg)
                except ValueError as exc:
                    record = self.tasks.active(arg.id)
                    if record is not None:
                        self.desk.finish(record, "failed", self.now, str(exc))
            elif op == "cancel":
                self.arbiter.cancel(arg)

    def use_plus(self) -> bool:
        """Put ABBRA-plus bidding on the drive mutex (once); ``False`` if the library or
        the robot cannot (no ``install_plus``, no drive): plus tasks then bid the paper way."""
        if self.plus_rule is None and not self._plus_unavailable:
            install = getattr(self.library, "install_plus", None)
            self.plus_rule = install(self.arbiter) if install is not None else None
            if self.plus_rule is None:
                self._plus_unavailable = True
                log.warning("plus bidding unavailable here; plus tasks bid the paper way")
        return self.plus_rule is not None

    def _note_pose(self, obs: Observation) -> None:
        p = obs.pose
        if not self.trail or math.dist(self.trail[-1], (p.x_m, p.y_m)) >= 0.1:
            self.trail.append((round(p.x_m, 3), round(p.y_m, 3)))
        for blob in obs.blobs:
            if blob.object is not None:
                self.seen_objects.add(blob.object)

    @property
    def late_policy(self) -> LatePolicy:
        return self.desk.late_policy

    @late_policy.setter
    def late_policy(self, policy: LatePolicy) -> None:
        self.desk.late_policy = policy

    def _publish_periodic(self, now: float) -> None:
        mono = self.monotonic()
        self.metrics.robot_time.set(now)
        if not len(self.hub):
            return
        if mono >= self._next_stream:
            # auction and robot messages take turns: each at stream_hz, half the sends a tick
            self._next_stream = mono + 0.5 / self.settings.stream_hz
            self._stream_turn = not self._stream_turn
            if self._stream_turn:
                self.hub.publish(self.views.auction_message(limit=100))
            else:
                self.hub.publish(self.views.robot_message())
        if mono >= self._next_metrics:
            self._next_metrics = mono + self.settings.metrics_every_s
            self.hub.publish(self.views.metrics_message())
