"""The fleet rig for the end-to-end tests: a fleet service on a test's nats-server and agents
whose robots are in memory (:class:`~app.fleet.memrobot.MemoryRobot`); the ``fleet`` fixture
(tests/fleet/conftest.py) builds it and stops everything it started."""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

from app.fleet.agent import Agent
from app.fleet.memrobot import MemoryRobot
from app.fleet.schemas import Point, TaskOrder
from app.fleet.service import FleetService
from app.store import Store

SPEED = 10.0


@dataclass
class Fleet:
    url: str
    db: Path
    svc: FleetService
    runner: asyncio.Task[None]
    robots: dict[str, MemoryRobot] = field(default_factory=dict)
    agents: dict[str, tuple[Agent, asyncio.Event, asyncio.Task[None]]] = field(default_factory=dict)

    async def add_agent(
        self, rid: str, pose: tuple[float, float], run_hz: float | None = 50
    ) -> MemoryRobot:
        """A robot that drives on its own at ``run_hz`` (``None``: only when advanced)."""
        robot = MemoryRobot(rid, pose, time_speed=SPEED, run_hz=run_hz)
        agent = Agent(robot, url=self.url, robot_id=rid)
        stop = asyncio.Event()
        self.robots[rid] = robot
        self.agents[rid] = (agent, stop, asyncio.create_task(agent.run(stop)))
        return robot

    async def kill_agent(self, rid: str) -> None:
        """The agent goes silent at once (no goodbye): its task is cancelled."""
        _, _, task = self.agents.pop(rid)
        task.cancel()
        with contextlib.suppress(BaseException):
            await task

    def order(self, label: str, x: float, y: float, deadline_s: float | None = None) -> TaskOrder:
        deadline = None if deadline_s is None else datetime.now(UTC) + timedelta(seconds=deadline_s)
        return TaskOrder(
            id=self.svc.new_id(), kind="goto", label=label, target=Point(x=x, y=y),
            deadline_at=deadline, constraint=None if deadline is None else "critical",
        )  # fmt: skip

    def all_finished(self) -> bool:
        return all(t.finished for t in self.svc.tasks.values())


async def start_service(url: str, db: Path) -> tuple[FleetService, asyncio.Task[None]]:
    svc = FleetService(url=url, store=Store(db), speed=SPEED)
    await svc.start()
    return svc, asyncio.create_task(svc.run())


async def stop_service(svc: FleetService, runner: asyncio.Task[None]) -> None:
    runner.cancel()
    with contextlib.suppress(BaseException):
        await runner
    await svc.close()
