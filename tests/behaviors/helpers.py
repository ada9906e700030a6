"""Small harness: run the library and the arbiter against the FakeDriver in simulated time."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from app.arbiter import Arbiter, StepResult
from app.behaviors import Library
from app.robot.driver import FakeDriver, Pose
from app.robot.world import World
from app.tasks import TaskKind, TaskSpec

DT_S = 0.1


def spec(tid: str, kind: TaskKind = TaskKind.GOTO, *, t: float = 0.0, **kw: object) -> TaskSpec:
    return TaskSpec(id=tid, kind=kind, label=tid, requested_t=t, **kw)  # type: ignore[arg-type]


def run(
    lib: Library,
    arbiter: Arbiter,
    driver: FakeDriver,
    until_s: float,
    on_step: Callable[[float, StepResult], None] | None = None,
) -> float:
    """Cycle until ``until_s`` or until no task is left; returns the time reached."""

    async def go() -> float:
        await driver.start()
        now = 0.0
        while now <= until_s:
            obs = await driver.read(now)
            snap = lib.snapshot(obs, now)
            res = arbiter.step(snap, now)
            await driver.write(res.commands, now)
            if on_step is not None:
                on_step(now, res)
            if not [t for t in arbiter.unfinished() if t.id != "safe-avoid"]:
                return now
            now = round(now + DT_S, 9)
        return now

    return asyncio.run(go())


def open_world() -> World:
    return World.build((20.0, 15.0), [[10.0, 0.0, 10.0, 9.0]])


def fake(x: float = 2.0, y: float = 2.0) -> FakeDriver:
    return FakeDriver(pose=Pose(x, y, 0.0))
