"""The driver against hand-built bytes on a raw pty: no emulator, no shared framing code.

The test side writes the real CAN trace (Orca's ``CAN_Data_logged.txt`` frames) as 18-byte
RMP messages built here from the fact sheet, and checks every byte the driver sends with its
own checksum: header, ID placement, clamped counts, the reset on connect, and zero motion
followed by the shutdown message (checksum 0xA4) when the driver closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import tty
from functools import partial

from app.robot.driver import DRIVE, DriveCommand, DriverMode
from app.robot.rmp.driver import RmpConfig, RmpDriver
from app.robot.rmp.shaping import ShapingLimits
from app.robot.rmp.transport import SerialTransport

from .rig import eventually

TRACE = [  # tractor mode, stationary (fact sheet section 1.8)
    (0x0403, "BF8FFFFF8F09FFFF"),
    (0x0404, "49C20000099D0001"),
    (0x0405, "0000000000000000"),
    (0x0406, "00010000018D0130"),
    (0x0407, "0000000000000000"),
    (0x0400, "07F005040D350423"),
    (0x0401, "0000000000000000"),
    (0x0680, "0005008000003E57"),
    (0x0402, "00000000FFE00212"),
]


def sheet_checksum(msg: bytes) -> int:
    s = sum(msg[:17])
    s = (s & 0xFF) + (s >> 8)
    s = (s & 0xFF) + (s >> 8)
    return (0x100 - (s & 0xFF)) & 0xFF


def rmp_message(can_id: int, hexdata: str) -> bytes:
    body = bytes([0xF0, 0x55, 0xAA, 0x00, can_id >> 3, (can_id & 7) << 5, 0, 8, 0])
    body += bytes.fromhex(hexdata)
    return body + bytes([sheet_checksum(body)])


async def test_driver_bytes_on_the_wire_match_the_fact_sheet() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    received = bytearray()
    cycle = b"".join(rmp_message(i, d) for i, d in TRACE)

    async def rmp() -> None:
        while True:
            with contextlib.suppress(BlockingIOError):
                os.write(master, cycle)
            with contextlib.suppress(BlockingIOError):
                received.extend(os.read(master, 4096))
            await asyncio.sleep(0.01)

    task = asyncio.create_task(rmp())
    limits = ShapingLimits(max_speed_mps=10.0, max_accel_mps2=0, max_decel_mps2=0)
    driver = RmpDriver(SerialTransport(os.ttyname(slave)), RmpConfig(limits=limits))
    try:
        await driver.start()
        assert driver.mode is DriverMode.RUNNING
        status = (await driver.read(0.0)).status
        assert status["base_battery_v"] == 76.0 and status["motors_enabled"] is True

        for command, counts in ((DriveCommand(0.5, 0.0), 166), (DriveCommand(9.0, 0.0), 1176)):
            await driver.write({DRIVE: command}, 0.0)
            await eventually(partial(sent_velocity, received, counts))
        await driver.close()
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        with contextlib.suppress(BlockingIOError):
            received.extend(os.read(master, 4096))
        os.close(master)
        os.close(slave)

    assert len(received) % 18 == 0
    msgs = [bytes(received[i : i + 18]) for i in range(0, len(received), 18)]
    for m in msgs:
        assert m[:6] == b"\xf0\x55\x00\x00\x00\x00" and m[8] == 0, m.hex(" ")
        assert m[17] == sheet_checksum(m), m.hex(" ")
        assert m[6:8] in (b"\x04\x13", b"\x04\x12")
    assert msgs[0][9:17] == bytes.fromhex("000000000032000F")  # reset all integrators first
    assert msgs[-1] == bytes.fromhex("F055000000000412000000000000000000A4")
    assert all(m[9:17] == bytes(8) for m in msgs[-4:-1])  # zero motion before the shutdown
    assert max(int.from_bytes(m[9:11], "big", signed=True) for m in msgs) == 1176


def sent_velocity(stream: bytearray, counts: int) -> bool:
    """Whether a complete host message with ``counts`` in slot 0 has been received."""
    wanted = counts.to_bytes(2, "big", signed=True)
    return any(stream[i + 9 : i + 11] == wanted for i in range(0, len(stream) - 17, 18))
