"""Moving RMP frames over a wire: python-can (any interface) or pyserial (USB/FTDI). I/O only.

Both transports speak :class:`~app.robot.rmp.types.CanFrame` and nothing else; encoding and
decoding belong to the codec. They are asyncio-friendly without busy loops: each owns a small
thread pool and runs the blocking ``recv``/``read`` there with a short timeout (50 ms), so the
event loop never blocks and a cancelled reader ends within one timeout.

* :class:`CanTransport` wraps ``can.Bus(interface=..., channel=...)``: ``socketcan`` on a
  robot, ``virtual`` in tests (in-process only), ``pcan``/``kvaser``/... elsewhere. CAN frames
  map one-to-one; the same class serves the host and the emulator.
* :class:`SerialTransport` wraps ``serial.serial_for_url`` (``/dev/ttyUSB0``, a pty's slave
  path, or ``loop://``) at 460800 baud 8N1, framing each frame in the 18-byte USB message and
  parsing the stream with a resynchronising :class:`~app.robot.rmp.framing.UsbDecoder`.

Failures of the link raise :class:`LinkError`; the driver reconnects.
"""

from __future__ import annotations

import asyncio
import contextlib
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Literal, Protocol

from app.robot.rmp.framing import UsbDecoder, encode_usb_from_rmp, encode_usb_to_rmp
from app.robot.rmp.types import CanFrame

RMP_BAUD = 460800
CAN_BITRATE = 500_000
READ_TIMEOUT_S = 0.05

Role = Literal["host", "rmp"]


class LinkError(Exception):
    """The link failed (port vanished, bus error); close and reconnect."""


class Transport(Protocol):
    """What the driver needs from a link."""

    @property
    def kind(self) -> str:
        """``"serial"`` or ``"can"``."""
        ...

    @property
    def description(self) -> str:
        """Port or interface:channel, for logs and ``info()``."""
        ...

    @property
    def is_open(self) -> bool: ...

    async def open(self) -> None: ...

    async def send(self, frame: CanFrame) -> None: ...

    async def receive(self, timeout_s: float = READ_TIMEOUT_S) -> list[CanFrame]:
        """Frames that arrived, waiting up to ``timeout_s`` for the first; ``[]`` on timeout."""
        ...

    async def close(self) -> None: ...

    def stats(self) -> dict[str, int]:
        """Counters: ``frames_received``, ``bad_frames`` and transport-specific ones."""
        ...


class _Threaded:
    """A private two-thread pool: one blocking reader, one blocking writer."""

    def __init__(self, name: str) -> None:
        self._name = name
        self._pool: ThreadPoolExecutor | None = None

    def _start_pool(self) -> None:
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix=self._name)

    async def _run(self, fn: Any, *args: Any) -> Any:
        if self._pool is None:
            raise LinkError(f"{self._name}: link is not open")
        return await asyncio.get_running_loop().run_in_executor(self._pool, fn, *args)

    async def _stop_pool(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            await asyncio.to_thread(pool.shutdown, True, cancel_futures=True)


class CanTransport(_Threaded):
    """A python-can bus carrying RMP frames (standard IDs, 8 bytes)."""

    def __init__(
        self,
        interface: str = "socketcan",
        channel: str = "can0",
        bitrate: int | None = CAN_BITRATE,
        **bus_kwargs: Any,
    ) -> None:
        super().__init__("rmp-can")
        self.interface = interface
        self.channel = channel
        self.bitrate = bitrate
        self.bus_kwargs = bus_kwargs
        self._bus: Any = None
        self._received = 0
        self._bad = 0
        self._sent = 0

    @property
    def kind(self) -> str:
        return "can"

    @property
    def description(self) -> str:
        return f"{self.interface}:{self.channel}"

    @property
    def is_open(self) -> bool:
        return self._bus is not None

    async def open(self) -> None:
        import can

        kwargs = dict(self.bus_kwargs)
        if self.bitrate is not None:
            kwargs["bitrate"] = self.bitrate
        try:
            self._bus = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
        except Exception as exc:  # python-can raises many kinds (CanError, OSError, ImportError)
            raise LinkError(f"cannot open CAN {self.description}: {exc}") from exc
        self._start_pool()

    async def send(self, frame: CanFrame) -> None:
        import can

        bus = self._bus
        if bus is None:
            raise LinkError(f"CAN {self.description} is not open")
        msg = can.Message(arbitration_id=frame.can_id, data=frame.data, is_extended_id=False)
        try:
            await self._run(bus.send, msg, READ_TIMEOUT_S)
        except (can.CanError, OSError, ValueError) as exc:
            raise LinkError(f"CAN {self.description} send failed: {exc}") from exc
        self._sent += 1

    async def send_many(self, frames: list[CanFrame]) -> None:
        """Send several frames in one trip to the writer thread (the emulator's 9 per cycle)."""
        import can

        bus = self._bus
        if bus is None:
            raise LinkError(f"CAN {self.description} is not open")
        msgs = [
            can.Message(arbitration_id=f.can_id, data=f.data, is_extended_id=False) for f in frames
        ]

        def send_all() -> None:
            for m in msgs:
                bus.send(m, READ_TIMEOUT_S)

        try:
            await self._run(send_all)
        except (can.CanError, OSError, ValueError) as exc:
            raise LinkError(f"CAN {self.description} send failed: {exc}") from exc
        self._sent += len(msgs)

    def _recv_blocking(self, timeout_s: float) -> list[Any]:
        bus = self._bus
        if bus is None:
            return []
        first = bus.recv(timeout_s)
        if first is None:
            return []
        out = [first]
        while len(out) < 256 and (more := bus.recv(0.0)) is not None:
            out.append(more)
        return out

    async def receive(self, timeout_s: float = READ_TIMEOUT_S) -> list[CanFrame]:
        import can

        try:
            msgs = await self._run(self._recv_blocking, timeout_s)
        except (can.CanError, OSError, ValueError, AttributeError) as exc:
            raise LinkError(f"CAN {self.description} receive failed: {exc}") from exc
        frames: list[CanFrame] = []
        for m in msgs:
            if m.is_error_frame or m.is_remote_frame or m.is_extended_id or m.dlc != 8:
                self._bad += 1
                continue
            frames.append(CanFrame(m.arbitration_id, bytes(m.data)))
        self._received += len(frames)
        return frames

    async def close(self) -> None:
        bus, self._bus = self._bus, None
        await self._stop_pool()
        if bus is not None:
            with contextlib.suppress(Exception):
                bus.shutdown()

    def stats(self) -> dict[str, int]:
        return {
            "frames_sent": self._sent,
            "frames_received": self._received,
            "bad_frames": self._bad,
        }


class SerialTransport(_Threaded):
    """The RMP's USB link (FTDI serial at 460800 8N1) carrying 18-byte messages.

    ``role="host"`` sends host-format messages and parses RMP-format ones (a driver);
    ``role="rmp"`` is the other way round (an emulator on a real serial port).
    """

    def __init__(self, url: str, baudrate: int = RMP_BAUD, role: Role = "host") -> None:
        super().__init__("rmp-serial")
        self.url = url
        self.baudrate = baudrate
        self.role: Role = role
        self._port: Any = None
        self._decoder = UsbDecoder("from_rmp" if role == "host" else "to_rmp")
        self._sent = 0

    @property
    def kind(self) -> str:
        return "serial"

    @property
    def description(self) -> str:
        return self.url

    @property
    def is_open(self) -> bool:
        return self._port is not None

    @property
    def decoder(self) -> UsbDecoder:
        return self._decoder

    async def open(self) -> None:
        import serial

        extra: dict[str, Any] = {} if "://" in self.url else {"exclusive": True}
        try:
            port = await asyncio.to_thread(
                serial.serial_for_url,
                self.url,
                baudrate=self.baudrate,
                bytesize=8,
                parity="N",
                stopbits=1,
                timeout=READ_TIMEOUT_S,
                write_timeout=0.5,
                **extra,
            )
            port.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open serial port {self.url}: {exc}") from exc
        self._port = port
        self._decoder.reset()  # a new stream; the counters carry on
        self._start_pool()

    async def send(self, frame: CanFrame) -> None:
        import serial

        port = self._port
        if port is None:
            raise LinkError(f"serial port {self.url} is not open")
        msg = encode_usb_to_rmp(frame) if self.role == "host" else encode_usb_from_rmp(frame)
        try:
            await self._run(port.write, msg)
        except (serial.SerialException, OSError, ValueError, TypeError) as exc:
            raise LinkError(f"serial port {self.url} write failed: {exc}") from exc
        self._sent += 1

    def _read_blocking(self) -> bytes:
        port = self._port
        if port is None:
            return b""
        data: bytes = port.read(max(1, port.in_waiting))
        return data

    async def receive(self, timeout_s: float = READ_TIMEOUT_S) -> list[CanFrame]:
        import serial

        try:
            data = await self._run(self._read_blocking)
        except (serial.SerialException, OSError, ValueError, TypeError) as exc:
            raise LinkError(f"serial port {self.url} read failed: {exc}") from exc
        return self._decoder.feed(data) if data else []

    async def close(self) -> None:
        port, self._port = self._port, None
        if port is not None and hasattr(port, "cancel_read"):
            with contextlib.suppress(Exception):
                port.cancel_read()
        await self._stop_pool()
        if port is not None:
            with contextlib.suppress(Exception):
                port.close()

    def stats(self) -> dict[str, int]:
        s = self._decoder.stats
        return {
            "frames_sent": self._sent,
            "frames_received": s.frames,
            "bad_frames": s.bad_frames,
            "skipped_bytes": s.skipped_bytes,
            "channel_b": s.channel_b,
        }
