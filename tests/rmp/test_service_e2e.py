"""The whole service (FastAPI app, runtime loop, arbiter, behaviors) driving the emulated RMP.

``create_app(settings)`` builds the control loop with ``--driver rmp-serial`` (the
emulator on a pty) or ``--driver rmp-can`` (the python-can virtual bus), exactly as
``abbra serve`` does; a goto task is posted over HTTP and driven to completion from the
driver's odometry. Real time is inherent (20 Hz loop and sender, 100 Hz emulator): every
wait polls with a deadline.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any, Literal

import httpx
import pytest

from app.api.app import create_app
from app.robot.rmp.emulator import EmulatorConfig, RmpEmulator
from app.settings import Settings

from .rig import make_emulator


@dataclass
class Served:
    client: httpx.AsyncClient
    emu: RmpEmulator
    app: Any

    async def task(self, task_id: str) -> dict[str, Any]:
        r = await self.client.get(f"/api/v1/tasks/{task_id}")
        assert r.status_code == 200, r.text
        body: dict[str, Any] = r.json()
        return body

    async def robot(self) -> dict[str, Any]:
        r = await self.client.get("/api/v1/robot")
        assert r.status_code == 200, r.text
        body: dict[str, Any] = r.json()
        return body

    async def until(self, check: Any, timeout_s: float = 30.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while True:
            value = await check()
            if value:
                return value
            assert time.monotonic() < deadline, "the service did not get there in time"
            await asyncio.sleep(0.1)


def stopped_by_runtime(served: Served) -> Any:
    """A check: the runtime's stop on the fault has reached the driver."""

    async def check() -> bool:
        return bool(served.app.state.shell.control.driver.stops >= 1)

    return check


def rmp_settings(kind: str, emu: RmpEmulator) -> dict[str, Any]:
    """The RMP options ``abbra serve --serial-port ...`` / ``--can-*`` would set."""
    if kind == "serial":
        return {"serial_port": emu.path}
    interface, _, channel = emu.path.partition(":")
    return {"can_interface": interface, "can_channel": channel}


@pytest.fixture(params=["serial", "can"])
async def served(request: pytest.FixtureRequest) -> AsyncIterator[Served]:
    kind = request.param
    # on serial, every 50th message is corrupted: bad frames must be counted and skipped
    emu, _ = make_emulator(kind, EmulatorConfig(), corrupt_every=50 if kind == "serial" else 0)
    await emu.start()
    driver: Literal["rmp-serial", "rmp-can"] = "rmp-serial" if kind == "serial" else "rmp-can"
    settings = Settings(driver=driver, db=":memory:", rate_hz=20.0, **rmp_settings(kind, emu))
    app = create_app(settings)
    try:
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=transport, base_url="http://rmp") as client:
                yield Served(client, emu, app)
    finally:
        await emu.close()


async def test_goto_is_driven_to_completion_from_odometry(served: Served) -> None:
    robot = await served.robot()
    assert robot["driver"]["model"] == "rmp200"
    assert set(robot["resources"]) == {"drive"}
    r = await served.client.post(
        "/api/v1/tasks", json={"kind": "goto", "target": {"x": 3.0, "y": 3.0}}
    )
    assert r.status_code == 201, r.text
    task_id = r.json()["id"]

    async def finished() -> dict[str, Any] | None:
        task = await served.task(task_id)
        return task if task["status"] in ("completed", "missed", "failed", "cancelled") else None

    task = await served.until(finished)
    assert task["status"] == "completed", task
    pose = (await served.robot())["pose"]
    assert math.hypot(pose["x"] - 3.0, pose["y"] - 3.0) < 0.5
    core = served.emu.core
    assert math.hypot(core.x_m + 2.0 - pose["x"], core.y_m + 2.0 - pose["y"]) < 0.05
    driver = (await served.robot())["driver"]
    if driver["transport"] == "serial":
        assert driver["frames_bad"] > 0
    assert driver["odometry_jumps"] == 0


async def test_camera_tasks_are_refused_naming_the_missing_resource(served: Served) -> None:
    r = await served.client.post("/api/v1/tasks", json={"kind": "find", "object": "red-ball"})
    assert r.status_code in (409, 422), r.text
    assert "camera" in r.text


async def test_stopping_status_frames_faults_the_robot_and_stops_it(served: Served) -> None:
    r = await served.client.post(
        "/api/v1/tasks", json={"kind": "goto", "target": {"x": 6.0, "y": 2.0}}
    )
    assert r.status_code == 201, r.text
    core = served.emu.core

    async def moving() -> bool:
        return core.linear_mps > 0.2

    await served.until(moving)
    core.streaming = False

    async def faulted() -> bool:
        robot = await served.robot()
        return robot["mode"] == "fault" and robot["driver"]["mode"] == "disconnected"

    await served.until(faulted, timeout_s=5.0)
    await served.until(stopped_by_runtime(served), timeout_s=5.0)
    mark = len(core.received)

    async def zeros_sent() -> bool:
        return len(core.received) >= mark + 5

    await served.until(zeros_sent, timeout_s=5.0)
    assert all(c.velocity_counts == 0 for c in list(core.received)[mark:])


async def test_pulling_the_link_faults_the_robot_and_zeroes_the_command(served: Served) -> None:
    r = await served.client.post(
        "/api/v1/tasks", json={"kind": "goto", "target": {"x": 6.0, "y": 2.0}}
    )
    assert r.status_code == 201, r.text
    core = served.emu.core

    async def moving() -> bool:
        return core.linear_mps > 0.2

    await served.until(moving)
    await served.emu.close()

    async def faulted() -> bool:
        robot = await served.robot()
        return robot["mode"] == "fault" and robot["driver"]["mode"] == "disconnected"

    await served.until(faulted, timeout_s=5.0)
    await served.until(stopped_by_runtime(served), timeout_s=5.0)
    driver = served.app.state.shell.control.driver
    assert driver.shaper.output.linear_mps == 0.0
    assert (await served.robot())["velocity"]["linear"] == 0.0
