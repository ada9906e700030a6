"""An RMP emulator: the other end of the wire, so the driver runs end to end without a robot.

The base's behaviour is :class:`~app.robot.rmp.emulator_core.EmulatorCore` (sans-I/O, tested
on a simulated clock: status cycle, 400 ms firmware timeout, config commands, shutdown).

:class:`RmpEmulator` runs a core at 100 Hz over a pty (:class:`PtyEndpoint`; the driver opens
the slave path with pyserial) or a python-can bus (:class:`CanEndpoint`). From a shell::

    python -m app.robot.rmp.emulator --serial          # prints the pty path, Ctrl-C to stop
    python -m app.robot.rmp.emulator --can virtual:chan

(python-can's ``virtual`` bus is in-process only; across processes use ``socketcan:vcan0``.)
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import sys
import time
import tty
from collections.abc import Callable, Sequence
from typing import Protocol

from app.robot.rmp.constants import (
    STATUS_PERIOD_S,
    RmpModel,
)
from app.robot.rmp.emulator_core import EmulatorConfig, EmulatorCore, ReceivedCommand
from app.robot.rmp.framing import UsbDecoder, encode_usb_from_rmp
from app.robot.rmp.transport import CanTransport, LinkError
from app.robot.rmp.types import CanFrame

__all__ = [
    "CanEndpoint",
    "EmulatorConfig",
    "EmulatorCore",
    "Endpoint",
    "PtyEndpoint",
    "ReceivedCommand",
    "RmpEmulator",
    "main",
]


# --- the wire ---------------------------------------------------------------------------------
class Endpoint(Protocol):
    async def open(self, on_frames: Callable[[list[CanFrame]], None]) -> None: ...
    async def send(self, frames: list[CanFrame]) -> None: ...
    async def close(self) -> None: ...
    def describe(self) -> str: ...


class PtyEndpoint:
    """The RMP's USB side on a pty master; the driver opens :attr:`path` with pyserial.

    ``corrupt_every=N`` flips a data byte in every Nth message (the driver must count and
    skip it); the emulator keeps the slave open itself so reads never see EIO between clients.
    """

    def __init__(self, corrupt_every: int = 0) -> None:
        self.corrupt_every = corrupt_every
        self.path = ""
        self.decoder = UsbDecoder("to_rmp")
        self.dropped_writes = 0
        self.messages = 0
        self._fds: tuple[int, int] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def open(self, on_frames: Callable[[list[CanFrame]], None]) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.path = os.ttyname(slave)
        self._fds = (master, slave)
        self._loop = asyncio.get_running_loop()

        def readable() -> None:
            try:
                data = os.read(master, 4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            frames = self.decoder.feed(data)
            if frames:
                on_frames(frames)

        self._loop.add_reader(master, readable)

    async def send(self, frames: list[CanFrame]) -> None:
        if self._fds is None:
            return
        chunks = []
        for f in frames:
            msg = bytearray(encode_usb_from_rmp(f))
            self.messages += 1
            if self.corrupt_every and self.messages % self.corrupt_every == 0:
                msg[10] ^= 0x5A
            chunks.append(bytes(msg))
        data = b"".join(chunks)
        try:
            if os.write(self._fds[0], data) < len(data):
                self.dropped_writes += 1  # a partial message: the reader must resynchronise
        except (BlockingIOError, InterruptedError):
            self.dropped_writes += 1  # nobody reads the slave: drop, like a full FTDI buffer
        except OSError:
            self.dropped_writes += 1

    async def close(self) -> None:
        fds, self._fds = self._fds, None
        if fds is None:
            return
        if self._loop is not None:
            with contextlib.suppress(Exception):
                self._loop.remove_reader(fds[0])
        for fd in fds:
            with contextlib.suppress(OSError):
                os.close(fd)

    def describe(self) -> str:
        return self.path


class CanEndpoint:
    """The RMP's CAN side on a python-can bus."""

    def __init__(self, interface: str = "virtual", channel: str = "rmp") -> None:
        self.transport = CanTransport(interface, channel)
        self._task: asyncio.Task[None] | None = None

    async def open(self, on_frames: Callable[[list[CanFrame]], None]) -> None:
        await self.transport.open()

        async def pump() -> None:
            while True:
                try:
                    frames = await self.transport.receive()
                except LinkError:
                    return
                if frames:
                    on_frames(frames)

        self._task = asyncio.create_task(pump(), name="rmp-emulator-can")

    async def send(self, frames: list[CanFrame]) -> None:
        with contextlib.suppress(LinkError):
            await self.transport.send_many(frames)

    async def close(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
        await self.transport.close()

    def describe(self) -> str:
        return self.transport.description


class RmpEmulator:
    """An :class:`EmulatorCore` ticking at 100 Hz on an :class:`Endpoint`."""

    def __init__(
        self,
        endpoint: Endpoint,
        config: EmulatorConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.endpoint = endpoint
        self.clock = clock
        self.core = EmulatorCore(config, now_s=clock())
        self._task: asyncio.Task[None] | None = None

    @classmethod
    def serial(cls, config: EmulatorConfig | None = None, corrupt_every: int = 0) -> RmpEmulator:
        return cls(PtyEndpoint(corrupt_every=corrupt_every), config)

    @classmethod
    def can(
        cls, interface: str = "virtual", channel: str = "rmp", config: EmulatorConfig | None = None
    ) -> RmpEmulator:
        return cls(CanEndpoint(interface, channel), config)

    @property
    def path(self) -> str:
        """The pty slave path (serial) or ``interface:channel`` (CAN)."""
        return self.endpoint.describe()

    async def start(self) -> None:
        def on_frames(frames: list[CanFrame]) -> None:
            now = self.clock()
            for f in frames:
                self.core.receive(f, now)

        await self.endpoint.open(on_frames)
        self._task = asyncio.create_task(self._tick(), name="rmp-emulator")

    async def _tick(self) -> None:
        next_s = self.clock()
        while True:
            next_s += STATUS_PERIOD_S
            delay = next_s - self.clock()
            if delay < -0.1:
                next_s = self.clock()  # fell far behind: skip, do not burst
            await asyncio.sleep(max(0.0, delay))
            frames = self.core.advance(self.clock())
            if frames:
                await self.endpoint.send(frames)

    async def close(self) -> None:
        """Stop ticking and release the wire (for the driver: the cable is pulled)."""
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
        await self.endpoint.close()

    async def __aenter__(self) -> RmpEmulator:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


async def _serve(emulator: RmpEmulator) -> None:
    """Run until SIGINT or SIGTERM, then close the wire."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    async with emulator:
        print(emulator.path, flush=True)
        if isinstance(emulator.endpoint, PtyEndpoint):
            hint = f"--driver rmp-serial --serial-port {emulator.path}"
        else:
            interface, _, channel = emulator.path.partition(":")
            hint = f"--driver rmp-can --can-interface {interface} --can-channel {channel}"
        print(f"RMP emulator ready; try: abbra serve {hint}  (Ctrl-C stops)", file=sys.stderr)
        await stop.wait()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.robot.rmp.emulator", description=__doc__)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--serial", action="store_true", help="serve on a new pty; prints its path")
    where.add_argument("--can", metavar="INTERFACE:CHANNEL", help="e.g. socketcan:vcan0")
    parser.add_argument("--rmp-model", default="rmp200", choices=[m.value for m in RmpModel])
    parser.add_argument("--corrupt-every", type=int, default=0, help="corrupt every Nth message")
    args = parser.parse_args(argv)
    config = EmulatorConfig(model=RmpModel(args.rmp_model))
    if args.serial:
        emulator = RmpEmulator.serial(config, corrupt_every=args.corrupt_every)
    else:
        interface, sep, channel = str(args.can).partition(":")
        if not sep or not interface or not channel:
            parser.error(f"--can: expected INTERFACE:CHANNEL, got {args.can!r}")
        emulator = RmpEmulator.can(interface, channel, config)
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(_serve(emulator))
    return 0


if __name__ == "__main__":
    sys.exit(main())
