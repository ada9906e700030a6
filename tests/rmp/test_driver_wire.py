"""RmpDriver against the emulator over a real pty (pyserial) and the python-can virtual bus.

Real time is inherent here (a 20 Hz sender, a 100 Hz emulator), so every wait polls with a
deadline; timing is judged from the timestamps the emulator recorded, never from sleeps.
"""

from __future__ import annotations

import itertools
import statistics
from collections.abc import AsyncIterator
from dataclasses import dataclass

import pytest

from app.robot.driver import DRIVE, DriveCommand, DriverMode
from app.robot.rmp.driver import RmpConfig, RmpDriver
from app.robot.rmp.emulator import RmpEmulator

from .rig import eventually, make_emulator


@dataclass
class Rig:
    emu: RmpEmulator
    driver: RmpDriver


@pytest.fixture(params=["serial", "can"])
async def rig(request: pytest.FixtureRequest) -> AsyncIterator[Rig]:
    emu, transport = make_emulator(request.param)
    await emu.start()
    driver = RmpDriver(transport(), RmpConfig())
    await driver.start()
    try:
        yield Rig(emu, driver)
    finally:
        await driver.close()
        await emu.close()


async def drive_until(rig: Rig, cmd: DriveCommand, predicate: object, timeout_s: float = 5) -> None:
    import asyncio
    import time

    deadline = time.monotonic() + timeout_s
    while not predicate():  # type: ignore[operator]
        assert time.monotonic() < deadline, "robot did not get there in time"
        await rig.driver.write({DRIVE: cmd}, 0.0)
        await asyncio.sleep(0.05)


async def test_driver_connects_and_resets_integrators(rig: Rig) -> None:
    assert rig.driver.mode is DriverMode.RUNNING
    resets = [c for c in rig.emu.core.received if c.config == 50]
    assert resets and resets[0].parameter == 0x0F


async def test_commanded_velocity_shows_up_in_odometry(rig: Rig) -> None:
    core, driver = rig.emu.core, rig.driver
    await drive_until(rig, DriveCommand(0.5, 0.2), lambda: driver.odometer.pose.x_m > 0.4)
    obs = await driver.read(0.0)
    assert obs.mode is DriverMode.RUNNING
    assert obs.linear_mps == pytest.approx(0.5, abs=0.05)
    assert obs.angular_radps == pytest.approx(0.2, abs=0.05)

    def settled() -> bool:  # stopped, and the last counters have been read
        pose = driver.odometer.pose
        return core.linear_mps == 0.0 and (
            abs(pose.x_m - core.x_m) < 0.005
            and abs(pose.y_m - core.y_m) < 0.005
            and abs(pose.heading_rad - core.heading_rad) < 0.005
        )

    await drive_until(rig, DriveCommand(0.0, 0.0), settled)
    assert core.x_m > 0.4 and core.heading_rad > 0.1


async def test_sender_runs_at_a_steady_rate(rig: Rig) -> None:
    # The exact cadence is checked on a simulated clock (test_driver_sim); on this shared
    # machine real time only supports robust statistics: medians and a large majority.
    core, driver = rig.emu.core, rig.driver
    start = len(core.received)
    await eventually(lambda: len(core.received) >= start + 30)
    sent = list(driver.send_times)[-30:]
    sent_gaps = [b - a for a, b in itertools.pairwise(sent)]
    assert statistics.median(sent_gaps) == pytest.approx(0.05, abs=0.01)
    in_window = [g for g in sent_gaps if 0.01 <= g <= 0.3]  # the RMP's 10-300 ms window
    assert len(in_window) >= 0.9 * len(sent_gaps), [round(g, 4) for g in sent_gaps]
    received = [c.t_s for c in list(core.received)[start:]]
    assert statistics.median([b - a for a, b in itertools.pairwise(received)]) == pytest.approx(
        0.05, abs=0.015
    )


async def test_stopping_status_frames_disconnects_and_commands_zero(rig: Rig) -> None:
    core = rig.emu.core
    await drive_until(rig, DriveCommand(0.5, 0.0), lambda: core.linear_mps > 0.4)
    core.streaming = False
    await drive_until(
        rig, DriveCommand(0.5, 0.0), lambda: rig.driver.mode is DriverMode.DISCONNECTED
    )
    mark = len(core.received)
    await drive_until(rig, DriveCommand(0.5, 0.0), lambda: len(core.received) >= mark + 5)
    assert all(c.velocity_counts == 0 for c in list(core.received)[mark:])
    core.streaming = True
    await drive_until(rig, DriveCommand(0.5, 0.0), lambda: core.cmd_velocity_counts > 0)
    assert rig.driver.mode is DriverMode.RUNNING
    assert rig.driver.info()["resumes"] == 1


async def test_pulling_the_link_disconnects(rig: Rig) -> None:
    await drive_until(rig, DriveCommand(0.3, 0.0), lambda: rig.emu.core.linear_mps > 0.2)
    await rig.emu.close()
    await eventually(lambda: rig.driver.mode is DriverMode.DISCONNECTED)
    obs = await rig.driver.read(0.0)
    assert obs.linear_mps == 0.0 and obs.fault
    assert rig.driver.shaper.output.linear_mps == 0.0


async def test_close_sends_zero_then_shutdown(rig: Rig) -> None:
    core = rig.emu.core
    await drive_until(rig, DriveCommand(0.4, 0.0), lambda: core.linear_mps > 0.3)
    await rig.driver.close()
    await eventually(lambda: core.shutdowns == 1)
    assert not core.powered and core.linear_mps == 0.0
    tail = list(core.received)[-3:]
    assert [(c.velocity_counts, c.turn_counts) for c in tail] == [(0, 0)] * 3


async def test_emulator_stops_the_wheels_400ms_after_the_last_command(rig: Rig) -> None:
    core = rig.emu.core
    await drive_until(rig, DriveCommand(0.4, 0.0), lambda: core.linear_mps > 0.3)
    rig.driver._tasks[1].cancel()  # the keep-alive dies (a hung host), nothing else changes
    await eventually(lambda: core.linear_mps == 0.0)
    last_s, stopped_s = core.timeouts[-1]
    assert 0.4 < stopped_s - last_s <= 0.42


async def test_bad_frames_are_counted_and_skipped_on_serial() -> None:
    emu, transport = make_emulator("serial", corrupt_every=7)
    async with emu:
        driver = RmpDriver(transport())
        await driver.start()
        try:
            await eventually(lambda: driver.info()["frames_bad"] >= 20)
            assert driver.mode is DriverMode.RUNNING
            assert driver.odometer.jumps == 0
        finally:
            await driver.close()


async def test_serial_driver_reconnects_when_the_port_comes_back(tmp_path: object) -> None:
    import os
    from pathlib import Path

    from app.robot.rmp.transport import SerialTransport

    link = Path(str(tmp_path)) / "ttyRMP"
    first, _ = make_emulator("serial")
    await first.start()
    os.symlink(first.path, link)
    driver = RmpDriver(SerialTransport(str(link)))
    await driver.start()
    rig = Rig(first, driver)
    second: RmpEmulator | None = None
    try:
        await drive_until(rig, DriveCommand(0.5, 0.0), lambda: driver.odometer.pose.x_m > 0.2)
        await first.close()
        await eventually(lambda: driver.mode is DriverMode.DISCONNECTED)
        second, _ = make_emulator("serial")
        await second.start()
        link.unlink()
        os.symlink(second.path, link)
        rig.emu = second
        x_before = driver.odometer.pose.x_m
        await drive_until(
            rig, DriveCommand(0.5, 0.0), lambda: driver.odometer.pose.x_m > x_before + 0.2
        )
        assert driver.mode is DriverMode.RUNNING
        assert driver.info()["connections"] == 2 and driver.odometer.jumps == 0
    finally:
        await driver.close()
        await first.close()
        if second is not None:
            await second.close()
