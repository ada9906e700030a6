"""Real wires for the end-to-end tests: the emulator on a pty or a python-can virtual bus."""

from __future__ import annotations

import asyncio
import itertools
import time
from collections.abc import Callable

from app.robot.rmp.emulator import EmulatorConfig, RmpEmulator
from app.robot.rmp.transport import CanTransport, SerialTransport, Transport

_channels = itertools.count()


async def eventually(predicate: Callable[[], bool], timeout_s: float = 5.0) -> None:
    """Poll ``predicate`` every 20 ms until it holds; fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        await asyncio.sleep(0.02)


def make_emulator(
    kind: str, config: EmulatorConfig | None = None, corrupt_every: int = 0
) -> tuple[RmpEmulator, Callable[[], Transport]]:
    """An emulator and a factory of host transports that reach it."""
    if kind == "serial":
        emu = RmpEmulator.serial(config, corrupt_every=corrupt_every)
        return emu, lambda: SerialTransport(emu.path)
    channel = f"rmp-test-{next(_channels)}-{time.monotonic_ns()}"
    emu = RmpEmulator.can("virtual", channel, config)
    return emu, lambda: CanTransport("virtual", channel)
