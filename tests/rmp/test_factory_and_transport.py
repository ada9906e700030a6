"""Building the driver from options, transports on their own, and the emulator's command line."""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from app.robot.driver import DriverMode, Pose, RobotDriver
from app.robot.rmp import codec
from app.robot.rmp.driver import RmpConfig, RmpDriver
from app.robot.rmp.factory import add_rmp_arguments, make_rmp_driver, parse_pose
from app.robot.rmp.transport import CanTransport, LinkError, SerialTransport

from .rig import eventually, make_emulator


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_rmp_arguments(parser)
    return parser.parse_args(list(argv))


def test_defaults_match_the_documented_cli() -> None:
    args = parse()
    assert (args.can_interface, args.can_channel, args.rmp_model) == ("socketcan", "can0", "rmp200")
    assert args.serial_port is None and args.turn_sign == 1
    assert args.turn_scale == pytest.approx(446.9, abs=0.01)


def test_serial_driver_is_built_from_options() -> None:
    argv = ["--serial-port", "/dev/ttyUSB0", "--rmp-model", "rmp50"]
    d = make_rmp_driver("rmp-serial", parse(*argv, "--turn-scale", "300", "--turn-sign", "-1"))
    assert isinstance(d, RmpDriver) and isinstance(d, RobotDriver)
    assert d.name == "rmp-serial" and d.info()["port"] == "/dev/ttyUSB0"
    assert d.config.turn_counts_per_radps == 300 and d.config.turn_sign == -1
    assert d.model.counts_per_mps == 401
    assert d.odometer.pose == Pose(2.0, 2.0, 0.0)
    assert d.config.limits.max_accel_mps2 == 1.0 and d.config.power_off_on_close


def test_can_driver_is_built_from_settings_like_objects() -> None:
    settings = {"can_interface": "virtual", "can_channel": "x", "rmp_start_pose": "1,2,0.5"}
    d = make_rmp_driver("rmp-can", settings)
    assert isinstance(d, RmpDriver)
    assert d.info()["channel"] == "virtual:x"
    assert d.odometer.pose == Pose(1.0, 2.0, 0.5)


def test_an_explicit_pose_wins() -> None:
    d = make_rmp_driver("rmp-can", parse(), pose=Pose(5.0, 6.0, 1.0))
    assert isinstance(d, RmpDriver) and d.odometer.pose == Pose(5.0, 6.0, 1.0)


@pytest.mark.parametrize(
    ("kind", "argv", "option"),
    [
        ("rmp-serial", [], "--serial-port"),
        ("rmp-can", ["--can-channel", ""], "--can-channel"),
        ("rmp-serial", ["--serial-port", "/dev/x", "--turn-scale", "0"], "--turn-scale"),
        ("rmp-serial", ["--serial-port", "/dev/x", "--rmp-max-accel", "-1"], "--rmp-max-accel"),
        ("rmp-serial", ["--serial-port", "/dev/x", "--rmp-start-pose", "1,2"], "--rmp-start-pose"),
        ("sim", [], "driver"),
    ],
)
def test_missing_or_bad_options_are_named(kind: str, argv: list[str], option: str) -> None:
    with pytest.raises(ValueError, match=f"^{option}"):
        make_rmp_driver(kind, parse(*argv))


def test_parse_pose_accepts_three_numbers() -> None:
    assert parse_pose(" 1.5, -2, 3.0 ") == Pose(1.5, -2.0, 3.0)


async def test_serial_transport_counts_unparseable_echoes_as_bad_frames() -> None:
    t = SerialTransport("loop://")
    await t.open()
    try:
        await t.send(codec.encode_motion(10, 0))  # loop:// echoes host-format bytes back
        frames: list[codec.CanFrame] = []
        for _ in range(20):
            frames += await t.receive()
            if t.stats()["bad_frames"]:
                break
        assert frames == [] and t.stats()["bad_frames"] == 1
    finally:
        await t.close()
    assert not t.is_open


async def test_opening_a_missing_port_raises_a_link_error_naming_it() -> None:
    with pytest.raises(LinkError, match="/dev/does-not-exist"):
        await SerialTransport("/dev/does-not-exist").open()
    with pytest.raises(LinkError, match="nosuchbus"):
        await CanTransport("nosuchbus", "can9").open()


async def test_can_transport_round_trips_standard_frames() -> None:
    a, b = CanTransport("virtual", "rt-test"), CanTransport("virtual", "rt-test")
    await a.open()
    await b.open()
    try:
        await a.send(codec.reset_integrators())
        got: list[codec.CanFrame] = []
        for _ in range(20):
            got += await b.receive()
            if got:
                break
        assert got == [codec.reset_integrators()]
    finally:
        await a.close()
        await b.close()


async def test_driver_without_a_robot_stays_disconnected_and_says_why() -> None:
    d = RmpDriver(SerialTransport("/dev/does-not-exist"), RmpConfig(connect_timeout_s=0.2))
    await d.start()
    try:
        obs = await d.read(0.0)
        assert obs.mode is DriverMode.DISCONNECTED
        assert "/dev/does-not-exist" in (obs.fault or "")
    finally:
        await d.close()
    assert d.mode is DriverMode.STOPPED


async def test_emulator_runs_from_the_command_line_until_interrupted(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.robot.rmp.emulator", "--serial"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    try:
        assert proc.stdout is not None
        path = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 20.0)
        assert path.strip().startswith("/dev/pts/")
        d = RmpDriver(SerialTransport(path.strip()), RmpConfig(power_off_on_close=False))
        await d.start()
        try:
            await eventually(lambda: d.mode is DriverMode.RUNNING)
        finally:
            await d.close()
        proc.send_signal(signal.SIGINT)
        assert await asyncio.wait_for(asyncio.to_thread(proc.wait), 10.0) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_emulator_cli_rejects_a_bad_can_spec() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "app.robot.rmp.emulator", "--can", "virtual"],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
        env={**os.environ},
        timeout=30,
    )
    assert out.returncode == 2 and "--can" in out.stderr


def test_make_emulator_helper_builds_both_kinds() -> None:
    serial, _ = make_emulator("serial")
    can, _ = make_emulator("can")
    assert serial.path == "" and can.path.startswith("virtual:")
