"""The event hub: fan-out of stream messages to bounded per-subscriber queues.

It lives on the web server's event loop, fed by :class:`StreamFeed` (one hand-over per
cycle, whatever the number of messages or clients). Publishing never awaits a subscriber:
each message is encoded once and put on every subscriber's own queue, where a full queue
drops its oldest message (a slow client loses old frames, never slows the loop or the
other clients); each WebSocket client's sender task drains its queue (``app.api.routes.stream``).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

from app.jsonio import dumps_text
from app.runtime import views
from app.runtime.state import CycleState
from app.settings import Settings


class Subscriber(asyncio.Queue[str]):
    """One client's bounded mailbox of encoded messages."""

    def offer(self, text: str) -> bool:
        """Enqueue without waiting; returns ``False`` when the oldest message had to go (only
        the hub's event loop touches the queue: nothing fills it in between)."""
        full = self.full()
        if full:
            self.get_nowait()
        self.put_nowait(text)
        return not full


class Hub:
    """Publishes messages to every subscriber; counts drops."""

    def __init__(self, maxsize: int = 256, on_drop: Callable[[int], None] | None = None) -> None:
        self.maxsize = maxsize
        self._subscribers: set[Subscriber] = set()
        self._on_drop = on_drop
        self.dropped = 0

    def __len__(self) -> int:
        return len(self._subscribers)

    def subscribe(self, first: dict[str, Any] | str | None = None) -> Subscriber:
        """A new subscriber; ``first`` (the snapshot, or its JSON text) is queued before
        anything published."""
        sub = Subscriber(self.maxsize)
        if first is not None:
            sub.offer(first if isinstance(first, str) else dumps_text(first))
        self._subscribers.add(sub)
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        self._subscribers.discard(sub)

    def publish(self, message: dict[str, Any]) -> None:
        if not self._subscribers:
            return
        text = dumps_text(message)
        lost = sum(not sub.offer(text) for sub in self._subscribers)
        if lost:
            self.dropped += lost
            if self._on_drop is not None:
                self._on_drop(lost)


@dataclass(eq=False)
class StreamFeed:
    """The control loop's listener that feeds a :class:`Hub` on another event loop.

    ``auction`` and ``robot`` messages take turns, each at ``stream_hz``; ``metrics`` every
    ``metrics_every_s``; a ``task`` message for every task event the stream shows."""

    hub: Hub
    loop: asyncio.AbstractEventLoop
    _: KW_ONLY
    resources: list[str]
    settings: Settings
    summary: Callable[[], dict[str, Any]]
    _next_stream: float = field(default=0.0, init=False)
    _turn: bool = field(default=False, init=False)
    _next_metrics: float = field(default=0.0, init=False)

    def __call__(self, state: CycleState) -> None:
        """On the loop's thread: one hand-over per cycle, nothing when nobody listens."""
        if len(self.hub):
            with contextlib.suppress(RuntimeError):  # the web server's loop has closed
                self.loop.call_soon_threadsafe(self.publish, state)

    def publish(self, state: CycleState) -> None:
        """On the hub's loop: the cycle's messages to every subscriber."""
        for item in state.events:
            if item.stream:
                self.hub.publish(views.task_message(state, item))
        mono = time.monotonic()
        if mono >= self._next_stream:
            self._next_stream = mono + 0.5 / self.settings.stream_hz
            self._turn = not self._turn
            if self._turn:
                self.hub.publish(views.auction_message(state, self.resources))
            else:
                self.hub.publish({"type": "robot", **views.robot(state, self.resources)})
        if mono >= self._next_metrics:
            self._next_metrics = mono + self.settings.metrics_every_s
            summary = self.summary()
            self.hub.publish(views.metrics_message(state, summary, len(self.hub), self.hub.dropped))
