"""Numbers for the RMP stack: codec throughput and the driver's keep-alive against the emulator.

    python -m app.robot.rmp.bench [--seconds 5] [--link serial|can]

Prints the codec's frames per second (USB de-framing, decoding, encoding), then runs the
driver against the emulator (a pty or the python-can virtual bus) commanding 0.5 m/s and
reports the command period (p50/p99/max, which must stay inside the RMP's 10-300 ms window),
status frames per second, bad frames, the odometry error against the emulator's true pose
and the process CPU time per wall second.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import math
import statistics
import sys
import time
from collections.abc import Sequence

from app.robot.driver import DRIVE, DriveCommand
from app.robot.rmp import codec
from app.robot.rmp.constants import RmpModel, model_constants
from app.robot.rmp.driver import RmpDriver
from app.robot.rmp.emulator import RmpEmulator
from app.robot.rmp.emulator_core import EmulatorCore
from app.robot.rmp.transport import CanTransport, SerialTransport, Transport


def bench_codec(n_cycles: int = 2000) -> dict[str, float]:
    model = model_constants(RmpModel.RMP200)
    frames = EmulatorCore().status_frames()
    stream = b"".join(codec.encode_usb_from_rmp(f) for f in frames) * n_cycles
    t0 = time.perf_counter()
    decoder = codec.UsbDecoder()
    out: list[codec.CanFrame] = []
    for i in range(0, len(stream), 4096):
        out += decoder.feed(stream[i : i + 4096])
    t1 = time.perf_counter()
    for f in out:
        codec.decode(f, model)
    t2 = time.perf_counter()
    for i in range(len(out)):
        codec.encode_usb_to_rmp(codec.encode_motion(i % 1000, 0))
    t3 = time.perf_counter()
    return {
        "usb_deframe_per_s": len(out) / (t1 - t0),
        "decode_per_s": len(out) / (t2 - t1),
        "encode_per_s": len(out) / (t3 - t2),
    }


async def bench_link(link: str, seconds: float) -> dict[str, float]:
    if link == "serial":
        emu = RmpEmulator.serial()
    else:
        emu = RmpEmulator.can("virtual", f"bench-{time.monotonic_ns()}")
    async with emu:
        interface, _, channel = emu.path.partition(":")
        transport: Transport = (
            SerialTransport(emu.path) if link == "serial" else CanTransport(interface, channel)
        )
        driver = RmpDriver(transport)
        await driver.start()
        received0 = driver.frames_received
        start_cmd = len(emu.core.received)
        cpu0, wall0 = time.process_time(), time.monotonic()
        while time.monotonic() - wall0 < seconds:
            await driver.write({DRIVE: DriveCommand(0.5, 0.3)}, 0.0)
            await asyncio.sleep(0.05)
        cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        times = [c.t_s for c in list(emu.core.received)[start_cmd:]]
        gaps_ms = sorted((b - a) * 1000.0 for a, b in itertools.pairwise(times))
        pose, core = driver.odometer.pose, emu.core
        info = driver.info()
        error_m = math.hypot(pose.x_m - core.x_m, pose.y_m - core.y_m)
        await driver.close()
    return {
        "command_period_ms_p50": statistics.median(gaps_ms),
        "command_period_ms_p99": gaps_ms[int(0.99 * (len(gaps_ms) - 1))],
        "command_period_ms_max": gaps_ms[-1],
        "status_frames_per_s": (info["frames_received"] - received0) / wall,
        "bad_frames": float(info["frames_bad"]),
        "odometry_error_m": error_m,
        "distance_m": math.hypot(core.x_m, core.y_m),
        "cpu_s_per_s": cpu / wall,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.robot.rmp.bench", description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--link", choices=("serial", "can", "both"), default="both")
    args = parser.parse_args(argv)
    for name, value in bench_codec().items():
        print(f"codec {name:<28} {value:>12,.0f}")
    links = ("serial", "can") if args.link == "both" else (args.link,)
    for link in links:
        for name, value in asyncio.run(bench_link(link, args.seconds)).items():
            print(f"{link:<6} {name:<28} {value:>12.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
