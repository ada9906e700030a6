"""The event hub: fan-out of stream messages to bounded per-subscriber queues.

Publishing never awaits a subscriber: each message is encoded to JSON once, then put on
every subscriber's own :class:`asyncio.Queue`; a full queue drops its oldest message (a slow
client loses old frames, never slows the loop or the other clients). Each WebSocket client
has a sender task that drains its queue (see ``app.api.stream``).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from typing import Any

from app.jsonio import dumps_text


class Subscriber:
    """One client's bounded mailbox of encoded messages."""

    def __init__(self, maxsize: int) -> None:
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=maxsize)
        self.dropped = 0

    def offer(self, text: str) -> bool:
        """Enqueue without waiting; returns ``False`` when an old message had to go."""
        dropped = False
        while True:
            try:
                self.queue.put_nowait(text)
                return not dropped
            except asyncio.QueueFull:
                with contextlib.suppress(asyncio.QueueEmpty):
                    self.queue.get_nowait()
                self.dropped += 1
                dropped = True

    async def get(self) -> str:
        return await self.queue.get()


class Hub:
    """Publishes messages to every subscriber; counts drops."""

    def __init__(self, maxsize: int = 256, on_drop: Callable[[int], None] | None = None) -> None:
        self.maxsize = maxsize
        self._subscribers: set[Subscriber] = set()
        self._on_drop = on_drop
        self.published = 0
        self.dropped = 0

    def __len__(self) -> int:
        return len(self._subscribers)

    def subscribe(self, first: dict[str, Any] | None = None) -> Subscriber:
        """A new subscriber; ``first`` (the snapshot) is queued before anything published."""
        sub = Subscriber(self.maxsize)
        if first is not None:
            sub.offer(encode(first))
        self._subscribers.add(sub)
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        self._subscribers.discard(sub)

    def publish(self, message: dict[str, Any]) -> None:
        if not self._subscribers:
            return
        text = encode(message)
        self.published += 1
        lost = 0
        for sub in self._subscribers:
            if not sub.offer(text):
                lost += 1
        if lost:
            self.dropped += lost
            if self._on_drop is not None:
                self._on_drop(lost)


def encode(message: dict[str, Any]) -> str:
    """Compact JSON; non-finite floats (never expected) become ``null`` instead of invalid JSON."""
    return dumps_text(message)
