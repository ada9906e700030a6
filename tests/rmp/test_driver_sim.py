"""RmpDriver logic against the emulator core on a simulated clock (no real time, no I/O)."""

from __future__ import annotations

import itertools
import math

import pytest

from app.robot.driver import DRIVE, STOP, DriveCommand, DriverMode
from app.robot.rmp import codec
from app.robot.rmp.constants import MSG_SHUTDOWN, ConfigCommand
from app.robot.rmp.driver import RmpConfig
from app.robot.rmp.emulator import EmulatorConfig
from app.robot.rmp.shaping import ShapingLimits

from .harness import SimLink

FAST = ShapingLimits(max_accel_mps2=0, max_decel_mps2=0, max_angular_accel_radps2=0)


async def connected(config: RmpConfig | None = None, emu: EmulatorConfig | None = None) -> SimLink:
    link = SimLink(config or RmpConfig(limits=FAST), emu or EmulatorConfig(max_accel_mps2=0))
    await link.open()
    await link.run(0.5)
    assert link.driver.mode is DriverMode.RUNNING
    return link


async def test_connect_resets_integrators_then_settles_before_moving() -> None:
    link = SimLink(RmpConfig(limits=FAST), EmulatorConfig(initial_counts=(555_000, 7, 8, 9)))
    await link.open()
    await link.run(0.5, DriveCommand(0.5, 0.0))
    first = link.transport.sent[0][1]
    assert first.can_id == 0x0413 and first.data[4:8] == b"\x00\x32\x00\x0f"
    reset_t = link.transport.sent[0][0]
    moving = [t for t, v, _ in link.motion_sent() if v != 0]
    assert moving and min(moving) >= reset_t + link.driver.config.reset_settle_s
    assert link.driver.odometer.jumps == 0
    assert link.driver.info()["connections"] == 1


async def test_commanded_velocity_shows_up_in_odometry() -> None:
    link = await connected()
    await link.run(2.0, DriveCommand(0.5, 0.0))
    obs = await link.driver.read(link.t_s)
    assert obs.mode is DriverMode.RUNNING
    assert obs.pose.x_m == pytest.approx(link.core.x_m, abs=0.005)
    assert obs.pose.x_m == pytest.approx(1.0, abs=0.06)
    assert obs.linear_mps == pytest.approx(0.5, abs=0.01)


async def test_arc_odometry_follows_the_true_pose() -> None:
    link = await connected()
    await link.run(3.0, DriveCommand(0.4, 0.5))
    pose = (await link.driver.read(link.t_s)).pose
    assert pose.x_m == pytest.approx(link.core.x_m, abs=0.01)
    assert pose.y_m == pytest.approx(link.core.y_m, abs=0.01)
    assert pose.heading_rad == pytest.approx(link.core.heading_rad, abs=0.01)
    assert (await link.driver.read(link.t_s)).angular_radps == pytest.approx(0.5, abs=0.01)


async def test_odometry_survives_a_counter_wrap_when_the_reset_fails() -> None:
    emu = EmulatorConfig(
        max_accel_mps2=0, initial_counts=(0xFFFF_FFFF - 5000, 0, 0, 0), honour_reset=False
    )
    link = await connected(emu=emu)
    await link.run(2.0, DriveCommand(0.6, 0.0))
    pose = (await link.driver.read(link.t_s)).pose
    assert pose.x_m == pytest.approx(link.core.x_m, abs=0.005)
    assert link.core.x_m > 1.0 and link.driver.odometer.jumps == 0


async def test_sender_keeps_the_steady_rate_even_without_writes() -> None:
    link = await connected()
    await link.run(1.0)
    times = [t for t, _, _ in link.motion_sent()]
    gaps = {round(b - a, 3) for a, b in itertools.pairwise(times)}
    assert gaps == {0.05}


async def test_watchdog_commands_zero_when_writes_stop() -> None:
    link = await connected()
    await link.run(0.5, DriveCommand(0.5, 0.0))
    assert link.motion_sent()[-1][1] == 166
    await link.run(0.6)  # the runtime went quiet for longer than command_timeout_s
    assert link.motion_sent()[-1][1:] == (0, 0)
    assert link.driver.info()["watchdog_trips"] == 1


async def test_fault_bit_stops_the_robot_and_clears_with_the_fault() -> None:
    link = await connected()
    await link.run(0.5, DriveCommand(0.5, 0.0))
    link.core.status1 |= 0x0040  # system integrity fault
    await link.run(0.1, DriveCommand(0.5, 0.0))
    obs = await link.driver.read(link.t_s)
    assert obs.mode is DriverMode.FAULT and obs.fault == "system_integrity_fault"
    assert link.motion_sent()[-1][1:] == (0, 0)
    link.core.status1 &= ~0x0040
    await link.run(0.2, DriveCommand(0.5, 0.0))
    assert link.driver.mode is DriverMode.RUNNING
    assert link.motion_sent()[-1][1] == 166


async def test_estop_switch_and_disabled_motors_are_faults() -> None:
    link = await connected()
    link.core.status2 = 0x0002
    link.core.status1 &= ~0x0080
    await link.run(0.1, DriveCommand(0.5, 0.0))
    obs = await link.driver.read(link.t_s)
    assert obs.mode is DriverMode.FAULT
    assert obs.fault == "estop_open_a, motors_disabled"


async def test_short_status_silence_disconnects_then_resumes_keeping_odometry() -> None:
    link = await connected()
    await link.run(1.0, DriveCommand(0.5, 0.2))
    link.core.streaming = False
    await link.run(0.4, DriveCommand(0.5, 0.2))
    obs = await link.driver.read(link.t_s)
    assert obs.mode is DriverMode.DISCONNECTED and obs.linear_mps == 0.0
    assert "no status" in (obs.fault or "")
    assert link.motion_sent()[-1][1:] == (0, 0)
    link.core.streaming = True
    await link.run(1.0, DriveCommand(0.5, 0.2))
    assert link.driver.mode is DriverMode.RUNNING
    info = link.driver.info()
    assert (info["connections"], info["link_losses"], info["resumes"]) == (1, 1, 1)
    resets = [f for _, f in link.transport.sent if f.data[4:6] == b"\x00\x32"]
    assert len(resets) == 1
    pose = link.driver.odometer.pose  # the motion during the gap is not lost
    assert pose.x_m == pytest.approx(link.core.x_m, abs=0.005)
    assert pose.y_m == pytest.approx(link.core.y_m, abs=0.005)


async def test_long_status_silence_reconnects_with_a_fresh_reset() -> None:
    link = await connected()
    await link.run(1.0, DriveCommand(0.5, 0.0))
    link.core.streaming = False
    await link.run(3.0, DriveCommand(0.5, 0.0))
    x_before = link.driver.odometer.pose.x_m
    link.core.streaming = True
    await link.run(1.0, DriveCommand(0.5, 0.0))
    assert link.driver.mode is DriverMode.RUNNING
    info = link.driver.info()
    assert (info["connections"], info["resumes"]) == (2, 0)
    resets = [f for _, f in link.transport.sent if f.data[4:6] == b"\x00\x32"]
    assert len(resets) == 2
    assert link.driver.odometer.jumps == 0
    assert link.driver.odometer.pose.x_m > x_before


async def test_powered_off_base_is_reported() -> None:
    link = await connected(emu=EmulatorConfig(max_accel_mps2=0, wake_on_command=False))
    link.core.receive(codec.shutdown(), link.t_s)
    await link.run(0.5)
    obs = await link.driver.read(link.t_s)
    assert obs.mode is DriverMode.DISCONNECTED
    assert obs.fault == "powerbase is off (0x0412 from the UI)"


async def test_acceleration_limit_ramps_the_sent_velocity() -> None:
    link = await connected(RmpConfig(limits=ShapingLimits(max_accel_mps2=1.0)))
    await link.run(0.3, DriveCommand(1.0, 0.0))
    sent = [v for _, v, _ in link.motion_sent() if v > 0]
    assert sent[:3] == [17, 33, 50]  # 0.05, 0.10, 0.15 m/s at 332 counts per m/s
    assert all(b - a <= 17 for a, b in itertools.pairwise(sent))


async def test_speed_and_turn_are_clamped_and_scaled() -> None:
    cfg = RmpConfig(
        limits=ShapingLimits(
            max_speed_mps=10, max_angular_radps=10, max_accel_mps2=0, max_angular_accel_radps2=0
        ),
        turn_counts_per_radps=300.0,
        turn_sign=-1,
    )
    link = await connected(cfg)
    await link.run(0.1, DriveCommand(0.3, 1.0))
    assert link.motion_sent()[-1][1:] == (100, -300)
    await link.run(0.1, DriveCommand(9.0, -9.0))
    assert link.motion_sent()[-1][1:] == (1176, 1024)


async def test_velocity_scale_is_configured_on_connect_and_compensated() -> None:
    link = await connected(RmpConfig(limits=FAST, velocity_scale=0.5))
    kinds = [f.data[5] for _, f in link.transport.sent if f.data[4:6] != b"\x00\x00"]
    assert kinds == [ConfigCommand.VELOCITY_SCALE, ConfigCommand.RESET_INTEGRATORS]
    await link.run(1.0, DriveCommand(0.4, 0.0))
    assert link.core.linear_mps == pytest.approx(0.4, abs=0.01)


async def test_non_drive_or_bad_commands_are_a_stop() -> None:
    link = await connected()
    await link.driver.write({DRIVE: DriveCommand(math.nan, 0.0)}, link.t_s)
    await link.run(0.1)
    assert link.motion_sent()[-1][1:] == (0, 0)
    await link.driver.write({DRIVE: None}, link.t_s)
    await link.run(0.1)
    assert link.driver.shaper.target == STOP


async def test_close_sends_zero_then_shutdown() -> None:
    link = await connected()
    await link.run(0.5, DriveCommand(0.5, 0.0))
    await link.driver.close()
    ids = [f.can_id for _, f in link.transport.sent[-4:]]
    assert ids == [0x0413, 0x0413, 0x0413, MSG_SHUTDOWN]
    assert all(f.data == bytes(8) for _, f in link.transport.sent[-4:])
    assert link.core.shutdowns == 1
    assert link.driver.mode is DriverMode.STOPPED and not link.transport.is_open


async def test_resources_and_info() -> None:
    link = await connected()
    d = link.driver
    assert d.resources == frozenset({"drive"})
    info = d.info()
    assert info["model"] == "rmp200" and info["transport"] == "memory"
    assert info["frames_received"] > 0 and info["last_status"]["motors_enabled"] is True


def test_bad_configuration_is_refused_naming_the_field() -> None:
    with pytest.raises(ValueError, match=r"^send_rate_hz"):
        RmpConfig(send_rate_hz=2.0)
    with pytest.raises(ValueError, match=r"^turn_sign"):
        RmpConfig(turn_sign=0)
