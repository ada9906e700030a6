"""Awards on their way: tasks just given to a robot that has not yet said it has them.

The fleet serialises awards: before a bid round it waits (at most :data:`SETTLE_S`) until
the previous winners report their tasks (an ``accepted`` event, or the task in a heartbeat),
so every quote sees the tasks already given out. A winner that is lost meanwhile, or slower
than :data:`SETTLE_S`, is not waited for.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Collection

SETTLE_S = 0.5
"""How long a round waits for the previous winner to report it has its task."""


class Unsettled:
    def __init__(self) -> None:
        self._waiting: dict[str, tuple[asyncio.Event, str, float]] = {}
        """Task id -> (set when the winner has it, the winner, monotonic award time)."""

    def awarded(self, task_id: str, robot: str) -> None:
        self._waiting[task_id] = (asyncio.Event(), robot, time.monotonic())

    def settled(self, task_id: str) -> None:
        waiting = self._waiting.pop(task_id, None)
        if waiting is not None:
            waiting[0].set()

    async def wait(self, alive: Collection[str]) -> None:
        """Until the last winners (among ``alive``) have their tasks, at most ``SETTLE_S``."""
        mono = time.monotonic()
        self._waiting = {
            k: v for k, v in self._waiting.items()
            if not v[0].is_set() and v[1] in alive and mono - v[2] < SETTLE_S
        }  # fmt: skip
        waits = [done.wait() for done, _, _ in self._waiting.values()]
        if waits:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.gather(*waits), SETTLE_S)
