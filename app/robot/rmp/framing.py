"""The RMP's USB framing: CAN frames wrapped in 18-byte messages with a checksum.

Over USB (an FTDI chip, ``/dev/ttyUSBn`` at 460800 baud 8N1) every CAN frame travels as an
18-byte message (``rmp-protocol.md`` section 2). The two directions differ:

* host -> RMP: ``F0 55 00 00 00 00 idH idL 00 d0..d7 ck`` (plain ID in bytes 6-7);
* RMP -> host: ``F0 55 ch 00 h4 h5 00 08 00 d0..d7 ck`` where ``ch`` is 0xAA (CAN channel A)
  or 0xBB (channel B) and the ID is "left aligned": ``ID = ((h4 << 3) | (h5 >> 5)) & 0xFFF``.

The checksum adds bytes 0..16 into 16 bits, folds the carry twice and takes the two's
complement of the low byte.

:class:`UsbDecoder` is a streaming, sans-I/O parser: feed it whatever bytes the port gave you
and it returns the complete frames. It resynchronises after garbage the robust way (Orca's):
a candidate start byte 0xF0 is accepted only when its 18-byte window has the 0x55 marker and a
valid checksum; otherwise it moves on by one byte. It counts bad frames and skipped bytes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from app.robot.rmp.types import CanFrame

FRAME_LEN = 18
START = 0xF0
MARKER = 0x55
CHANNEL_A = 0xAA
CHANNEL_B = 0xBB

Direction = Literal["from_rmp", "to_rmp"]


def checksum(message: bytes | bytearray) -> int:
    """The checksum of the first 17 bytes of a USB message."""
    total = sum(message[:17]) & 0xFFFF
    for _ in range(2):
        total = (total & 0xFF) + (total >> 8)
    return (-total) & 0xFF


def _seal(body: bytearray) -> bytes:
    body.append(checksum(body))
    return bytes(body)


def encode_usb_to_rmp(frame: CanFrame) -> bytes:
    """The 18-byte message a host sends for ``frame`` (byte 2 = 0x00, as every driver does)."""
    body = bytearray((START, MARKER, 0, 0, 0, 0, frame.can_id >> 8, frame.can_id & 0xFF, 0))
    body += frame.data
    return _seal(body)


def encode_usb_from_rmp(frame: CanFrame, channel: int = CHANNEL_A) -> bytes:
    """The 18-byte message the RMP sends for ``frame`` (used by the emulator and tests)."""
    h4 = (frame.can_id >> 3) & 0xFF
    h5 = (frame.can_id & 0x07) << 5
    body = bytearray((START, MARKER, channel, 0, h4, h5, 0, 8, 0))
    body += frame.data
    return _seal(body)


@dataclass(slots=True)
class FramingStats:
    """What a decoder has seen so far."""

    frames: int = 0
    """Good frames returned."""
    bad_frames: int = 0
    """Windows that started with F0 55 but failed the checksum or had a bad channel byte."""
    skipped_bytes: int = 0
    """Bytes thrown away while resynchronising."""
    channel_b: int = 0
    """Good frames from CAN channel B, dropped (every driver uses channel A)."""


class UsbDecoder:
    """Streaming parser of 18-byte USB messages; no I/O.

    ``direction="from_rmp"`` parses what the RMP sends (the host side), ``"to_rmp"`` what the
    host sends (the emulator side).
    """

    def __init__(self, direction: Direction = "from_rmp", keep_channel_b: bool = False) -> None:
        self.direction: Direction = direction
        self.keep_channel_b = keep_channel_b
        self.stats = FramingStats()
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes buffered, waiting for the rest of a message."""
        return len(self._buf)

    def reset(self) -> None:
        """Drop buffered bytes (a reopened port starts a new stream); counters stay."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[CanFrame]:
        """Add ``data`` and return every complete, valid frame it finished."""
        buf = self._buf
        buf += data
        out: list[CanFrame] = []
        pos = 0
        n = len(buf)
        while pos < n:
            start = buf.find(START, pos)
            if start < 0:
                self.stats.skipped_bytes += n - pos
                pos = n
                break
            self.stats.skipped_bytes += start - pos
            pos = start
            if n - pos < FRAME_LEN:
                if n - pos >= 2 and buf[pos + 1] != MARKER:
                    self.stats.skipped_bytes += 1
                    pos += 1
                    continue
                break  # wait for the rest
            window = bytes(buf[pos : pos + FRAME_LEN])
            if window[1] != MARKER:
                self.stats.skipped_bytes += 1
                pos += 1
                continue
            frame = self._parse(window) if checksum(window) == window[17] else None
            if frame is None:
                self.stats.bad_frames += 1
                pos += 1
                continue
            pos += FRAME_LEN
            if frame is _CHANNEL_B:
                self.stats.channel_b += 1
                continue
            self.stats.frames += 1
            out.append(frame)
        del buf[:pos]
        return out

    def _parse(self, window: bytes) -> CanFrame | None:
        data = window[9:17]
        if self.direction == "to_rmp":
            return CanFrame(((window[6] << 8) | window[7]) & 0x7FF, data)
        channel = window[2]
        if channel not in (CHANNEL_A, CHANNEL_B):
            return None
        can_id = ((window[4] << 3) | (window[5] >> 5)) & 0x7FF
        if channel == CHANNEL_B and not self.keep_channel_b:
            return _CHANNEL_B
        return CanFrame(can_id, data)


_CHANNEL_B = CanFrame(0, bytes(8))
"""Sentinel: a valid frame from channel B (counted and dropped)."""
