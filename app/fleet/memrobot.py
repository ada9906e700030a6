"""A robot in memory: a point that drives straight to its planned tasks, in plan order.

For protocol tests and the fleet benchmark's many agents: it implements
:class:`~app.fleet.port.RobotPort` with the same schedule and bid code as the real agent
(:mod:`app.fleet.schedule`), but no physics, no map and no store. :meth:`MemoryRobot.advance`
moves it by ``dt`` robot seconds (a test drives it; :meth:`MemoryRobot.start` with
``run_hz`` also runs it on a timer).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Literal

from app.fleet.port import Bid, EventSink, LocalEvent, Refusal, RobotStatus
from app.fleet.schedule import Point, Stop, predict, quote
from app.fleet.schemas import FINISHED, PlannedTask, TaskOrder

ARRIVED_M = 0.05


@dataclass(slots=True)
class _Task:
    order: TaskOrder
    attempt: int
    status: str = "queued"
    seq: int = 0


class MemoryRobot:
    def __init__(
        self,
        pose: tuple[float, float] = (0.0, 0.0),
        *,
        speed_mps: float = 1.0,
        time_speed: float = 1.0,
        run_hz: float | None = None,
        epoch: datetime | None = None,
    ) -> None:
        self.x, self.y = pose
        self.speed_mps = speed_mps
        self.time_speed = time_speed
        self.run_hz = run_hz
        self.epoch = epoch or datetime.now(UTC)
        self.t = 0.0
        self.estopped = False
        self.plan: list[_Task] = []
        self.known: dict[tuple[str, int], _Task] = {}
        self._sink: EventSink | None = None
        self._runner: asyncio.Task[None] | None = None

    # -- clock -------------------------------------------------------------------------
    def wall(self, t: float) -> datetime:
        return self.epoch + timedelta(seconds=t / self.time_speed)

    def robot_t(self, at: datetime) -> float:
        return (at - self.epoch).total_seconds() * self.time_speed

    def _travel(self, a: Point, b: Point) -> float:
        return math.dist(a, b) / self.speed_mps

    def _stops(self) -> list[Stop]:
        return [self._stop(t.order) for t in self.plan]

    def _stop(self, order: TaskOrder) -> Stop:
        point = None if order.target is None else (order.target.x, order.target.y)
        deadline = math.inf if order.deadline_at is None else self.robot_t(order.deadline_at)
        return Stop(order.id, point, deadline)

    # -- RobotPort ---------------------------------------------------------------------
    async def start(self, on_event: EventSink) -> None:
        self._sink = on_event
        if self.run_hz:
            self._runner = asyncio.create_task(self._run(), name="memory-robot")

    async def _run(self) -> None:
        assert self.run_hz
        loop = asyncio.get_running_loop()
        m0, t0 = loop.time(), self.t
        while True:
            await asyncio.sleep(1.0 / self.run_hz)
            self.advance(t0 + (loop.time() - m0) * self.time_speed - self.t)

    async def close(self) -> None:
        if self._runner is not None:
            self._runner.cancel()
            with contextlib.suppress(BaseException):
                await self._runner

    async def quote(self, task: TaskOrder) -> Bid | Refusal:
        if task.target is None:
            return Refusal(f"kind: {task.kind!r} needs a camera this robot lacks", "kind")
        q = quote((self.x, self.y), self.t, self._stops(), self._stop(task), self._travel)
        eta = None if q.eta_t is None else self.wall(q.eta_t)
        return Bid(eta, q.marginal_s, q.feasible, len(self.plan))

    async def accept(self, task: TaskOrder, attempt: int) -> Refusal | None:
        if (task.id, attempt) in self.known:
            return None
        if task.target is None:
            return Refusal(f"kind: {task.kind!r} needs a camera this robot lacks", "kind")
        q = quote((self.x, self.y), self.t, self._stops(), self._stop(task), self._travel)
        rec = _Task(task, attempt)
        self.known[(task.id, attempt)] = rec
        self.plan.insert(q.position, rec)
        self._emit(rec, "accepted", "queued")
        return None

    async def drop(self, task_id: str, why: Literal["cancel", "revoke"]) -> bool:
        for rec in self.plan:
            if rec.order.id == task_id:
                self.plan.remove(rec)
                self._emit(rec, "cancelled" if why == "cancel" else "revoked", "cancelled")
                return True
        return False

    async def estop(self) -> None:
        self.estopped = True

    async def release(self) -> None:
        self.estopped = False

    def status(self) -> RobotStatus:
        etas = predict((self.x, self.y), self.t, self._stops(), self._travel)
        plan = [
            PlannedTask(
                id=r.order.id,
                attempt=r.attempt,
                status=r.status,  # type: ignore[arg-type]
                eta_at=None if e is None else self.wall(e),
                feasible=None if e is None else e <= self._stop(r.order).deadline_t + 1e-6,
            )
            for r, e in zip(self.plan, etas, strict=True)
        ]
        return RobotStatus(
            mode="estopped" if self.estopped else "running",
            fault=None,
            pose=(self.x, self.y, 0.0),
            velocity=(0.0 if self.estopped or not self.plan else self.speed_mps, 0.0),
            plan=plan,
            driver={"name": "memory"},
            resources=["drive"],
            speed=self.time_speed,
        )

    # -- motion ------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Move ``dt`` robot seconds along the plan, finishing tasks on arrival."""
        if self.estopped:
            self.t += dt
            return
        budget = dt
        while self.plan and budget > 0:
            rec = self.plan[0]
            stop = self._stop(rec.order)
            if rec.status == "queued":
                rec.status = "active"
                self._emit(rec, "started", "active")
            if stop.deadline_t < self.t and rec.order.constraint != "preferred":
                self.plan.pop(0)
                self._emit(rec, "missed", "missed")
                continue
            assert stop.point is not None
            d = math.dist((self.x, self.y), stop.point)
            step = self.speed_mps * budget
            if d <= step + ARRIVED_M:
                used = d / self.speed_mps
                self.x, self.y = stop.point
                self.t += used
                budget -= used
                self.plan.pop(0)
                self._emit(rec, "completed", "completed")
            else:
                f = step / d
                self.x += (stop.point[0] - self.x) * f
                self.y += (stop.point[1] - self.y) * f
                self.t += budget
                budget = 0.0
        self.t += max(budget, 0.0)

    def _emit(self, rec: _Task, kind: str, status: str) -> None:
        rec.seq += 1
        if status in FINISHED or status == "active":
            rec.status = status
        if self._sink is not None:
            self._sink(
                LocalEvent(
                    rec.order.id,
                    rec.attempt,
                    rec.seq,
                    kind,
                    status,  # type: ignore[arg-type]
                    self.wall(self.t),
                )
            )
