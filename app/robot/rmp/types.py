"""The one value every layer of the RMP stack passes around: a CAN frame (ID + 8 bytes).

The codec builds and reads them, the USB framing wraps them in 18-byte messages, the CAN
transport maps them one-to-one onto python-can messages.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class CanFrame:
    """A standard (11-bit ID) CAN frame with exactly 8 data bytes, as the RMP always uses."""

    can_id: int
    data: bytes

    def __post_init__(self) -> None:
        if not 0 <= self.can_id <= 0x7FF:
            raise ValueError(f"can_id: {self.can_id:#x} is not an 11-bit standard ID")
        if len(self.data) != 8:
            raise ValueError(f"data: expected 8 bytes, got {len(self.data)}")

    def __str__(self) -> str:
        return f"{self.can_id:04X} {self.data.hex(' ').upper()}"
