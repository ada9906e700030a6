"""A robot in memory: a point that drives straight to its planned tasks, in plan order.

For protocol tests and the fleet benchmark's many agents: it implements
:class:`~app.fleet.port.RobotPort` with the same plan and bid code as the real agent
(:class:`~app.fleet.plan.AgentPlan`, on :mod:`app.fleet.allocation`), but no physics, no
map and no store. :meth:`MemoryRobot.advance` moves it by ``dt`` robot seconds (a test drives
it; with ``run_hz`` :meth:`MemoryRobot.start` also runs it on a timer).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Literal

from app.fleet.allocation import Task
from app.fleet.plan import AgentPlan
from app.fleet.port import Bid, EventSink, LocalEvent, Refusal, RobotStatus
from app.fleet.routes import euclidean
from app.fleet.schemas import PlannedTask, Status, TaskOrder

ARRIVED_M = 0.05


@dataclass(slots=True)
class _Task:
    order: TaskOrder
    attempt: int
    status: Status = "queued"
    seq: int = 0


class MemoryRobot:
    def __init__(
        self,
        robot_id: str = "memory",
        pose: tuple[float, float] = (0.0, 0.0),
        *,
        speed_mps: float = 1.0,
        time_speed: float = 1.0,
        run_hz: float | None = None,
        epoch: datetime | None = None,
    ) -> None:
        self.x, self.y = pose
        self.time_speed = time_speed
        self.speed_mps = speed_mps
        self.run_hz = run_hz
        self.epoch = epoch or datetime.now(UTC)
        self.t = 0.0
        self.estopped = False
        self.plan = AgentPlan(robot_id, euclidean(speed_mps))
        self.open: dict[str, _Task] = {}
        self._sink: EventSink | None = None
        self._runner: asyncio.Task[None] | None = None

    # -- clock -------------------------------------------------------------------------
    def wall(self, t: float) -> datetime:
        return self.epoch + timedelta(seconds=t / self.time_speed)

    def robot_t(self, at: datetime) -> float:
        return (at - self.epoch).total_seconds() * self.time_speed

    def _task(self, order: TaskOrder) -> Task | None:
        if order.target is None:
            return None
        deadline = math.inf if order.deadline_at is None else self.robot_t(order.deadline_at)
        return Task(order.id, (order.target.x, order.target.y), deadline)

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

    def _refusal(self, order: TaskOrder) -> Refusal | None:
        if order.target is None:
            return Refusal(f"kind: {order.kind!r} needs a camera this robot lacks", "kind")
        return None

    async def quote(self, task: TaskOrder) -> Bid | Refusal:
        refusal = self._refusal(task)
        if refusal is not None:
            return refusal
        q = self.plan.quote(self._task(task), (self.x, self.y), self.t)
        eta = None if q.eta_t is None else self.wall(q.eta_t)
        return Bid(eta, q.marginal_s, q.feasible, len(self.open), q.min_slack_s, q.busy_s)

    async def accept(self, task: TaskOrder, attempt: int) -> Refusal | None:
        known = self.open.get(task.id)
        if known is not None and known.attempt == attempt:
            return None
        refusal = self._refusal(task)
        if refusal is not None:
            return refusal
        if known is not None:
            self.plan.remove(task.id)
        rec = self.open[task.id] = _Task(task, attempt)
        self.plan.add(task.id, self._task(task), (self.x, self.y), self.t)
        self._emit(rec, "accepted", "queued")
        return None

    async def drop(self, task_id: str, attempt: int, why: Literal["cancel", "revoke"]) -> bool:
        rec = self.open.get(task_id)
        if rec is None or rec.attempt > attempt:
            return False
        del self.open[task_id]
        self.plan.remove(task_id)
        self._emit(rec, "cancelled" if why == "cancel" else "revoked", "cancelled")
        return True

    async def estop(self) -> None:
        self.estopped = True

    async def release(self) -> None:
        self.estopped = False

    def status(self) -> RobotStatus:
        etas = self.plan.etas((self.x, self.y), self.t)
        plan = []
        for tid in self.plan.order():
            rec, eta = self.open[tid], etas.get(tid)
            plan.append(
                PlannedTask(
                    id=tid,
                    attempt=rec.attempt,
                    status=rec.status,
                    eta_at=None if eta is None else self.wall(eta),
                    feasible=None if eta is None else eta <= self.plan.deadline(tid) + 1e-6,
                )
            )
        moving = not self.estopped and bool(self.open)
        return RobotStatus(
            mode="estopped" if self.estopped else "running",
            fault=None,
            pose=(self.x, self.y, 0.0),
            velocity=(self.speed_mps if moving else 0.0, 0.0),
            plan=plan,
            driver={"name": "memory"},
            resources=["drive"],
            speed=self.time_speed,
            drive_mps=self.speed_mps,
        )

    # -- motion ------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Move ``dt`` robot seconds along the plan, finishing tasks on arrival."""
        end = self.t + dt
        while not self.estopped and self.t < end:
            order = [t for t in self.plan.order() if t in self.plan.tasks]
            if not order:
                break
            rec, task = self.open[order[0]], self.plan.tasks[order[0]]
            if rec.status == "queued":
                self.plan.active = task.id
                self._emit(rec, "active", "active")
            if task.deadline < self.t and rec.order.constraint != "preferred":
                self._finish(rec, "missed")
                continue
            d = math.dist((self.x, self.y), task.point)
            step = self.speed_mps * (end - self.t)
            if d <= step + ARRIVED_M:
                self.t += d / self.speed_mps
                self.x, self.y = task.point
                self._finish(rec, "completed")
            else:
                f = step / d
                self.x += (task.point[0] - self.x) * f
                self.y += (task.point[1] - self.y) * f
                self.t = end
        self.t = max(self.t, end)

    def _finish(self, rec: _Task, status: Literal["completed", "missed"]) -> None:
        self.open.pop(rec.order.id, None)
        self.plan.remove(rec.order.id)
        self._emit(rec, status, status)

    def _emit(self, rec: _Task, kind: str, status: Status) -> None:
        rec.seq += 1
        rec.status = status
        if self._sink is not None:
            at = self.wall(self.t)
            self._sink(LocalEvent(rec.order.id, rec.attempt, rec.seq, kind, status, at))
