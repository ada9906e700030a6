"""A simulated wire: RmpDriver <-> EmulatorCore in memory, stepped by a simulated clock."""

from __future__ import annotations

from app.robot.driver import DRIVE, DriveCommand
from app.robot.rmp.driver import RmpConfig, RmpDriver
from app.robot.rmp.emulator import EmulatorConfig, EmulatorCore
from app.robot.rmp.types import CanFrame


class MemoryTransport:
    """Delivers every sent frame straight to an emulator core at the harness's time."""

    def __init__(self, link: SimLink) -> None:
        self.link = link
        self.sent: list[tuple[float, CanFrame]] = []
        self._open = False

    @property
    def kind(self) -> str:
        return "memory"

    @property
    def description(self) -> str:
        return "memory"

    @property
    def is_open(self) -> bool:
        return self._open

    async def open(self) -> None:
        self._open = True

    async def send(self, frame: CanFrame) -> None:
        self.sent.append((self.link.t_s, frame))
        self.link.core.receive(frame, self.link.t_s)

    async def receive(self, timeout_s: float = 0.05) -> list[CanFrame]:
        return []

    async def close(self) -> None:
        self._open = False

    def stats(self) -> dict[str, int]:
        return {"frames_sent": len(self.sent), "frames_received": 0, "bad_frames": 0}


class SimLink:
    """10 ms emulator cycles, a driver tick every ``1 / send_rate_hz``, no real time."""

    def __init__(
        self,
        config: RmpConfig | None = None,
        emulator: EmulatorConfig | None = None,
    ) -> None:
        self.t_s = 0.0
        self.core = EmulatorCore(emulator, now_s=0.0)
        self.transport = MemoryTransport(self)
        self.driver = RmpDriver(self.transport, config, clock=lambda: self.t_s)
        self._cycle = 0
        self._ticks_per_send = round(100 / self.driver.config.send_rate_hz)

    async def open(self) -> None:
        await self.transport.open()

    async def run(self, duration_s: float, command: DriveCommand | None = None) -> None:
        """Advance ``duration_s``; with ``command`` the runtime writes it every 50 ms."""
        for _ in range(round(duration_s * 100)):
            self._cycle += 1
            self.t_s = self._cycle * 0.01
            for frame in self.core.advance(self.t_s):
                self.driver.handle_frame(frame, self.t_s)
            if command is not None and self._cycle % 5 == 0:
                await self.driver.write({DRIVE: command}, self.t_s)
            if self._cycle % self._ticks_per_send == 0:
                await self.driver.tick(self.t_s)

    def motion_sent(self) -> list[tuple[float, int, int]]:
        """(time, velocity counts, turn counts) of every plain motion command sent."""
        out = []
        for t, f in self.transport.sent:
            if f.can_id == 0x0413 and f.data[4:6] == b"\x00\x00":
                v = int.from_bytes(f.data[0:2], "big", signed=True)
                w = int.from_bytes(f.data[2:4], "big", signed=True)
                out.append((t, v, w))
        return out
