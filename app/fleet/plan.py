"""An agent's predicted schedule: its open tasks in the order it expects to serve them.

The numbers are :mod:`app.fleet.allocation`'s (the code ``abbra bench fleet`` measures):
the robot's :class:`~app.fleet.allocation.RobotPlan` is free at the end of the task it is
doing now (or where it stands), then serves its stops in order; a quote is
:func:`~app.fleet.allocation.bid` (cheapest place that keeps every on-time task on time,
ABBRA-plus rollouts when insertion fails, for plans of up to a dozen stops); an accepted
task goes where :func:`~app.fleet.allocation.assign` puts it; ETAs come from
:func:`~app.fleet.allocation.predict`. When no place keeps every deadline, the quote is
marked infeasible and gives the completion the task would have at the end of the plan, so
the fleet can still give it to the robot that would be least late.

Tasks without a known place (``find``, an object nobody has seen) have no prediction: they
are kept after the planned stops. Times are the robot's seconds; pure, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from app.fleet.allocation import RobotPlan, Task, assign, bid, predict
from app.fleet.routes import Point, Travel

DEEP_MAX_STOPS = 12
"""Plans longer than this skip the ABBRA-plus rollouts when insertion fails (a rollout is
``O(n^3)``: past a dozen stops it would not answer within a bid round)."""


@dataclass(frozen=True, slots=True)
class Quote:
    feasible: bool
    eta_t: float | None
    marginal_s: float | None
    min_slack_s: float | None
    busy_s: float


class AgentPlan:
    def __init__(self, robot_id: str, travel: Travel) -> None:
        self.robot_id = robot_id
        self.travel = travel
        self.tasks: dict[str, Task] = {}
        self.stops: tuple[str, ...] = ()
        self.unplaced: list[str] = []
        self.active: str | None = None

    def __contains__(self, task_id: object) -> bool:
        return task_id in self.tasks or task_id in self.unplaced

    def order(self) -> list[str]:
        """Every open task, in the order the robot expects to serve them."""
        first = [self.active] if self.active in self.tasks else []
        return first + [t for t in self.stops if t != self.active] + self.unplaced

    def robot_plan(self, here: Point, now: float) -> RobotPlan:
        stops = tuple(t for t in self.stops if t != self.active)
        if self.active in self.tasks:
            point = self.tasks[self.active].point
            return RobotPlan(self.robot_id, point, now + self.travel(here, point), stops)
        return RobotPlan(self.robot_id, here, now, stops)

    def quote(self, task: Task | None, here: Point, now: float) -> Quote:
        plan = self.robot_plan(here, now)
        busy = max(0.0, max(self.etas(here, now).values(), default=now) - now)
        if task is None:
            return Quote(True, None, None, None, busy)
        b = bid(plan, task, self.tasks, now, self.travel, deep=self._deep(plan))
        if b.feasible:
            return Quote(True, b.eta, b.marginal_travel, b.min_slack, busy)
        tail = replace(plan, stops=(*plan.stops, task.id))
        eta = predict(tail, {**self.tasks, task.id: task}, now, self.travel).eta()[task.id]
        return Quote(False, eta, None, None, busy)

    def add(self, task_id: str, task: Task | None, here: Point, now: float) -> None:
        if task_id in self:
            return
        if task is None:
            self.unplaced.append(task_id)
            return
        plan = self.robot_plan(here, now)
        b = bid(plan, task, self.tasks, now, self.travel, deep=self._deep(plan))
        self.tasks[task_id] = task
        if b.feasible:
            self.stops = assign(plan, b, self.tasks, now, self.travel).stops
        else:
            self.stops = (*plan.stops, task_id)

    @staticmethod
    def _deep(plan: RobotPlan) -> bool:
        return len(plan.stops) <= DEEP_MAX_STOPS

    def remove(self, task_id: str) -> None:
        self.tasks.pop(task_id, None)
        self.stops = tuple(t for t in self.stops if t != task_id)
        if task_id in self.unplaced:
            self.unplaced.remove(task_id)
        if self.active == task_id:
            self.active = None

    def etas(self, here: Point, now: float) -> dict[str, float]:
        """Predicted completion of every task with a known place."""
        plan = self.robot_plan(here, now)
        out = predict(plan, self.tasks, now, self.travel).eta()
        if self.active in self.tasks:
            out[self.active] = plan.free_at
        return out

    def deadline(self, task_id: str) -> float:
        task = self.tasks.get(task_id)
        return math.inf if task is None else task.deadline
