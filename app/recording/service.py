"""What ``abbra serve`` hangs off the control loop: winners history, recording, Foxglove.

:class:`Recording` is one cycle listener. On the loop thread it compares the holders with
the last cycle's (a change becomes a store row for ``GET /api/v1/auctions``) and, when
recording or serving Foxglove, puts the frozen state on the recorder's queue; everything
else (frames, JSON, MCAP, WebSocket) happens on the recorder's thread and the SDK's.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import Any

from app.recording.cycles import StateFrames
from app.recording.session import world_map
from app.recording.winners import WinnerLog
from app.recording.writer import Recorder, RotatingMcap, Sink

log = logging.getLogger("abbra.recording")

LAYOUT = Path(__file__).with_name("foxglove-layout.json")
"""The Foxglove app layout to import (3D map/pose/scan, levels, winners, latest auction)."""

QUEUE_CYCLES = 256
"""States the writer may fall behind by (12.8 s at 20 Hz) before it drops cycles."""


def kind_of(state: Any, resource: str, behavior_id: str | None) -> str | None:
    """The behavior kind of a resource's holder (``goto``, ``visit``...), from its bid."""
    rec = state.auctions.get(resource)
    outcome = getattr(rec, "outcome", None)
    if outcome is not None and outcome.index is not None:
        bid = rec.bids[outcome.index]
        if bid.behavior == behavior_id:
            return str(bid.kind)
    return behavior_id


class Recording:
    """Winner changes to the store; with sinks, every cycle to them (files, Foxglove)."""

    def __init__(self, control: Any, settings: Any) -> None:
        self.winners = WinnerLog(control.store)
        sinks: list[Sink] = []
        self.live: Any = None
        if settings.record_dir:
            stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
            sinks.append(RotatingMcap(settings.record_dir, stamp=stamp,
                                      max_bytes=int(settings.record_max_mb * (1 << 20)),
                                      max_s=settings.record_max_s))  # fmt: skip
        if settings.foxglove:
            from app.recording.live import FoxgloveLive

            self.live = FoxgloveLive(settings.foxglove_host, settings.foxglove_port, settings.token)
            sinks.append(self.live)
            print(
                f"abbra: Foxglove on ws://{settings.foxglove_host}:{self.live.port} "
                f"(layout: {LAYOUT})" + (" (?token= or a bearer header)" if settings.token else ""),
                file=sys.stderr,
                flush=True,
            )
        self.recorder: Recorder | None = None
        if sinks:
            # A queued state keeps its bid tables alive: a short queue bounds the memory.
            self.recorder = Recorder(sinks, convert=StateFrames(), queue_size=QUEUE_CYCLES)
            self.recorder.set_map(world_map(control.world, control.now), control.now)

    def __call__(self, state: Any) -> None:
        changes = self.winners.changes(
            state.holders, state.label_of, lambda r, b: kind_of(state, r, b)
        )
        if changes:
            self.winners.observe(state.t, changes)
        if self.recorder is not None:
            self.recorder.record(state)

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
            if self.recorder.dropped:
                log.warning("recording dropped %d cycles (the writer fell behind)",
                            self.recorder.dropped)  # fmt: skip
