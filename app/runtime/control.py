"""The control loop: one object owns the robot, the arbiter and the tasks (ros2_control style).

One cycle (:meth:`ControlLoop.step`) at robot time ``now``: the tasks a scenario schedules
for now are submitted; the driver's reading becomes the library's snapshot; the arbiter
steps (a behavior that raises fails its own task there); its commands are written (zero
velocity unless the mode is ``running``); task events become records, store rows (written
without waiting) and stream events; a new frozen :class:`~app.runtime.state.CycleState` is
published, the clock ticks one period and every listener is called with the state.
Commands (:mod:`app.runtime.commands`) are answered between cycles (:meth:`ControlLoop.call`).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from prometheus_client import generate_latest

from app.arbiter import Arbiter, StepResult
from app.arbiter.goal import Goal, LatePolicy
from app.clock import Clock
from app.robot.driver import DRIVE, DriverMode, MapSource, Observation, RobotDriver, zero_commands
from app.robot.world import World
from app.runtime import latches, views
from app.runtime.commands import Auctions, Cancel, Command, EStop, Release, Submit, Submitted
from app.runtime.errors import Conflict, NotFound, Unavailable
from app.runtime.metrics import LoopMetrics
from app.runtime.observed import Observed
from app.runtime.pacer import pacing
from app.runtime.state import CycleState, Listeners
from app.runtime.taskrecord import TaskRecord
from app.runtime.tasktable import TaskTable
from app.settings import Settings
from app.store import Store

if TYPE_CHECKING:
    from app.behaviors.library import Library
    from app.scenarios.schedule import Schedule
    from app.tasks import TaskSpec

log = logging.getLogger("abbra.runtime")


class ControlLoop(Listeners):
    """Owns the driver, the arbiter, the behavior library, the task table and store writes."""

    def __init__(
        self,
        *,
        driver: RobotDriver,
        library: Library,
        world: World,
        settings: Settings,
        clock: Clock,
        store: Store,
        late_policy: LatePolicy | None = None,
        schedule: Schedule | None = None,
        period_s: float | None = None,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self.driver = driver
        self.library = library
        self.world = world
        self.settings = settings
        self.clock = clock
        self.store = store
        self.schedule = schedule
        self.metrics = LoopMetrics()
        self.monotonic = monotonic
        self.resources = sorted(driver.resources)
        self.arbiter = Arbiter(self.resources)
        self.table = TaskTable(
            clock=clock,
            library=library,
            store=store,
            metrics=self.metrics,
            settings=settings,
            late_policy=LatePolicy(late_policy or settings.late_policy),
            pause=self.clear_of_wakeup,
        )
        self.period_s = period_s or settings.period_s  # a scenario's own, else from rate_hz
        self.per_tick, self.tick_s = pacing(  # cycles per wake-up, wall seconds between
            self.period_s, settings.speed, settings.min_tick_s, settings.max_batch_cycles
        )
        self.estopped = False
        self.fault: str | None = None
        self.started = False
        self.running = False
        self.cycles = 0
        self.last_obs: Observation | None = None
        self.last_snap: Any = None
        self.last_result: StepResult | None = None
        self.last_cycle_mono = monotonic()
        self.standing: dict[str, Goal] = {}
        self._plus_tried = False
        self._stopped_sent = False
        self.observed = Observed()
        self._estimates: dict[str, float] = {}
        self._static: dict[str, Any] = {}
        self._planning = asyncio.Lock()
        self.next_wake: float | None = None  # monotonic time of the next paced wake-up
        self.state = CycleState(t=clock.now(), cycle=0, clock_t=clock.now(), period_s=self.period_s)
        if settings.bidding == "plus":
            self.use_plus()

    @property
    def mode(self) -> str:
        if self.estopped:
            return "estopped"
        return "running" if self.fault is None else "fault"

    @property
    def now(self) -> float:
        return self.clock.now()

    async def start(self) -> None:
        """Open the store, start the driver, restore unfinished tasks."""
        await asyncio.to_thread(self.store.open)
        self.estopped = await latches.restore(self.store, self.clock)
        await self.driver.start()
        for goal in self.library.standing_goals():
            self.standing[goal.id] = goal
            self.arbiter.add(goal)
        now = self.now  # the first reading is the first cycle's (a read here would be extra)
        live, done, top = await asyncio.to_thread(self.store.load_live, self.settings.recent_tasks)
        for goal in self.table.restore(live, done, top, now):
            self._add_goal(goal, now)
        self.table.flush()
        await self.store.flush()
        if self.schedule is not None:
            await self.schedule.adopt(self.store, now)
        self.started = True
        self.last_cycle_mono = self.monotonic()  # the watchdog counts from here, not from __init__
        self._publish(cycle_done=False)

    async def shutdown(self) -> None:
        """Zero velocity as the last command, close the driver, flush and close the store."""
        now = self.now
        zero = functools.partial(self.driver.write, zero_commands(self.resources), now)
        for last in (zero, self.driver.stop, self.driver.close):
            with contextlib.suppress(Exception):  # a lost link must not leave the store open
                await last()
        if self.started:
            self.table.flush()
            self.store.set_meta_nowait("stopped_at", self.table.at(now))
            latches.keep_time(self.store, now)
            await asyncio.to_thread(self.store.close)
        self.started = False

    async def call(self, cmd: Command) -> Any:
        """Answer ``cmd`` now, on this event loop (see :mod:`app.runtime.commands`); a caller
        that gives up does not cancel it."""
        return await asyncio.shield(asyncio.ensure_future(self._answer(cmd)))

    async def clear_of_wakeup(self) -> None:
        """Yield; and while the next wake-up is nearer than ``command_window_s``, wait until
        it has passed: work started now (a command, a slice of a batch) could delay it."""
        left = math.inf if self.next_wake is None else self.next_wake - self.monotonic()
        window = self.settings.command_window_s
        await asyncio.sleep(left + 0.0002 if 0.0 < left < window else 0.0)

    async def _answer(self, cmd: Command) -> Any:
        await self.clear_of_wakeup()
        if isinstance(cmd, Submit):
            return await self._submit(cmd)
        if isinstance(cmd, Cancel):
            return await self._cancel(cmd.task_id)
        if isinstance(cmd, EStop | Release):
            self.estopped = engage = isinstance(cmd, EStop)
            if engage:
                await self._safe_stop()
                self._stopped_sent = True  # cycles until the release write zero velocity
            self._publish(cycle_done=False)
            await latches.save_estop(self.store, engage)  # the stop holds even if this fails
            return None
        if isinstance(cmd, Auctions):
            return views.auctions(self.state, self.resources, cmd.limit)
        raise TypeError(f"not a command: {cmd!r}")

    async def _submit(self, cmd: Submit) -> Submitted:
        replayed = await self.table.replay(cmd)
        if replayed is not None:
            return replayed
        now = self.now
        accepted = await self.table.accept(cmd, now, self.last_snap, self._plan)
        await self.table.each(accepted.goals, lambda _, goal: self._add_goal(goal, now))
        self._publish(cycle_done=False)
        try:
            return await self.table.committed(accepted, cmd.idempotency_key)
        except Unavailable:
            for record in accepted.records:
                self.arbiter.cancel(record.id)
            self._publish(cycle_done=False)
            raise

    async def _plan(self, specs: Sequence[TaskSpec]) -> None:
        """Plan the paths new goals need (milliseconds each) in a worker thread first."""
        lib = self.library
        points = {p for s in specs if (p := lib.unplanned(s.kind, s.target, s.object))}
        async with self._planning if points else contextlib.nullcontext():  # few need to
            for point in points:
                await asyncio.to_thread(lib.plan_ahead, point)

    async def _cancel(self, task_id: str) -> TaskRecord:
        record = self.table.get(task_id)
        stored = None if record is not None else await self.store.get_task(task_id)
        if record is None and stored is None:
            raise NotFound(f"id: no task {task_id!r}", "id")
        if record is None or record.finished:
            status = record.status if record is not None else stored and stored.data["status"]
            raise Conflict(f"id: task {task_id!r} is already {status}; nothing to cancel", "id")
        estimate = self._estimates.get(task_id)
        record = self.table.finish(record, "cancelled", self.now, "cancelled by request", estimate)
        self.arbiter.cancel(task_id)
        commit = self.table.flush()
        self._publish(cycle_done=False)
        try:
            await (commit or self.store.flush())
        except Exception as exc:
            msg = f"store: cancelled, not saved yet ({exc}); saved when the store works again"
            raise Unavailable(msg) from exc
        return record

    def _add_goal(self, goal: Goal, now: float) -> None:
        record = self.table.active(goal.id)
        if record is not None and record.spec.bidding == "plus":
            self.use_plus()
        try:
            self.arbiter.add(goal)
        except Exception as exc:  # the task fails; its submission is still answered
            if record is not None:
                why = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
                self.table.finish(record, "failed", now, why)

    async def step(self) -> StepResult | None:
        """One control cycle at the clock's ``now``; then the clock ticks one period."""
        t0 = time.perf_counter()
        now = self.now
        if self.schedule is not None and len(self.schedule):
            for goal in self.schedule.feed(self.table, now, self.last_snap):
                self._add_goal(goal, now)
        result: StepResult | None = None
        fault: str | None = None
        obs: Observation | None = None
        try:
            obs = await self.driver.read(now)
        except Exception as exc:
            fault = f"driver read: {type(exc).__name__}: {exc}"
        if obs is not None:
            self.last_obs = obs
            self.observed.note(obs)
            if isinstance(self.driver, MapSource) and (wm := self.driver.world_map()):
                self.world = wm.world  # a map the robot published (the library follows too)
            if obs.mode in (DriverMode.FAULT, DriverMode.DISCONNECTED) or obs.fault:
                fault = f"driver: {obs.fault or obs.mode.value}"
            try:
                self.last_snap = self.library.snapshot(obs, now)
                result = self.arbiter.step(self.last_snap, now)
            except Exception as exc:
                fault = fault or f"cycle: {type(exc).__name__}: {exc}"
        self.fault = fault
        if fault is not None:
            self.metrics.driver_faults.inc()
        running = self.mode == "running" and result is not None
        commands = dict(result.commands) if running and result is not None else None
        try:
            await self.driver.write(commands or zero_commands(self.resources), now)
        except Exception as exc:
            self.fault = fault or f"driver write: {type(exc).__name__}: {exc}"  # the cause first
            running = False
        if not running and not self._stopped_sent:
            await self._safe_stop()
        self._stopped_sent = not running
        if result is not None:
            self.last_result = result
            unlocated = self.library.unlocated()  # no estimate while a place is unknown
            self._estimates = {
                tid: est for tid, est in self.arbiter.estimates().items() if tid not in unlocated
            }
            self.table.apply(result, now, self._estimates)
            gone = self.arbiter.remove_finished()
            self.library.forget(gone)  # at once: 1,000 ended gotos would live on for a second
            self._renew_standing(gone)
        self.table.flush()
        self.cycles += 1
        if self.cycles % max(1, round(self.settings.rate_hz)) == 0:  # about a robot second
            latches.keep_time(self.store, now)
        self.metrics.cycle(time.perf_counter() - t0)
        self.metrics.robot_time.set(now)
        self.last_cycle_mono = self.monotonic()
        self.clock.tick(self.period_s)
        self._publish(cycle_done=True, t=now)
        self.tell(self.state)
        return result

    async def crashed(self, exc: Exception) -> None:
        """A cycle raised (a bug in the shell): fault, keep time moving, stop the robot."""
        self.clock.tick(self.period_s)
        await self.stop_for(f"loop: {type(exc).__name__}: {exc}")

    async def stop_for(self, fault: str) -> None:
        """Fault (until the next good cycle) and stop the robot now; the watchdog's too."""
        self.fault = fault
        await self._safe_stop()
        self._publish(cycle_done=False)

    def summary(self) -> dict[str, Any]:  # what the API reads (app.api.shell.LoopParts)
        return self.metrics.summary()

    async def loop_metrics(self) -> bytes:
        return generate_latest(self.metrics.registry)

    def use_plus(self) -> None:
        """Put ABBRA-plus bidding on the drive mutex (once); a robot that cannot (no drive)
        warns, and its plus tasks bid the paper way."""
        if not self._plus_tried:
            self._plus_tried = True
            if self.library.install_plus(self.arbiter) is None:
                log.warning("plus bidding unavailable here; plus tasks bid the paper way")

    async def _safe_stop(self) -> None:
        with contextlib.suppress(Exception):
            async with asyncio.timeout(1.0):
                await self.driver.stop()

    def _renew_standing(self, gone: list[str]) -> None:
        """A standing goal (safe-avoid) that ended (its behavior raised) is added afresh."""
        ended = self.standing.keys() & set(gone)
        for goal in self.library.standing_goals() if ended else ():
            if goal.id in ended:
                log.warning("standing goal %s ended; adding it again", goal.id)
                self.standing[goal.id] = goal
                self.arbiter.add(goal)

    def _publish(self, *, cycle_done: bool, t: float | None = None) -> None:
        """Swap in a new state; a cycle's also refreshes what only cycles change."""
        if cycle_done or not self._static:
            holders = self.last_result.holders if self.last_result is not None else {}
            drive = holders.get(DRIVE)
            task = drive[0] if drive is not None and self.table.active(drive[0]) else None
            self._static = self.observed.parts(
                self.driver, self.library, self.last_snap, task, self.standing
            )
        self.metrics.estopped.set(int(self.estopped))
        tasks, recent = self.table.views()
        result = self.last_result
        self.state = CycleState(
            t=self.state.t if t is None else t,
            cycle=self.cycles,
            clock_t=self.now,
            period_s=self.period_s,
            mode=self.mode,
            estop=self.estopped,
            fault=self.fault,
            obs=self.last_obs,
            holders=dict(result.holders) if result is not None else {},
            auctions=dict(result.auctions) if result is not None else {},
            events=tuple(self.table.events),
            tasks=tasks,
            estimates=self._estimates,
            recent=recent,
            running=self.running,
            mono=self.last_cycle_mono,
            store=latches.health(self.store),
            **self._static,
        )
        if cycle_done:
            self.table.events = []
