"""What a headless scenario run keeps of each cycle, read from the loop's published state.

:class:`Tracker` is a listener of the :class:`~app.runtime.control.ControlLoop`: after every
cycle it notes each change of winner per resource (the ``timeline`` and the ``winners``
series of the plots), the trajectory and distance, when each task first bid and first won,
and the final events; and hands the recorder its :class:`~app.recording.capture.Capture`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from app.recording.capture import Capture
from app.runtime.control import ControlLoop
from app.runtime.state import CycleState

#: How often the trajectory is sampled for the plots.
TRAIL_EVERY_S = 0.25
_FINAL = frozenset({"completed", "missed", "failed", "cancelled"})


def _r(v: float | None) -> float | None:
    return None if v is None else round(v, 3)


class Tracker:
    def __init__(self, loop: ControlLoop, on_cycle: Callable[[Capture], None] | None) -> None:
        self.loop = loop
        self.on_cycle = on_cycle
        resources = loop.resources
        self.timeline: list[dict[str, Any]] = []
        self.winners: dict[str, list[tuple[float, str | None]]] = {r: [] for r in resources}
        self.holders: dict[str, tuple[str, str] | None] = dict.fromkeys(resources)
        self.trail: list[tuple[float, float, float]] = []
        self.events: list[dict[str, Any]] = []
        self.distance_m = 0.0
        self.first_won: dict[str, float] = {}
        self.first_bid: dict[str, float] = {}
        self.detail: dict[str, str | None] = {}
        self.labels: dict[str, str] = {}
        """Task id -> label, growing as tasks arrive (the recorder reads it later)."""
        self._kinds: dict[str, str] = {}
        self._last_xy: tuple[float, float] | None = None
        self._next_trail = 0.0

    def __call__(self, state: CycleState) -> None:
        now = state.t
        for item in state.events:
            ev, tid = item.event, item.task.id
            self.labels.setdefault(tid, item.task.spec.label)
            kind = ev["kind"]
            if kind == "won":
                self.first_won.setdefault(tid, now)
            elif kind == "active":
                self.first_bid.setdefault(tid, now)
            elif kind in _FINAL and item.task.finished:
                self.detail[tid] = ev["detail"]
                label = item.task.spec.label
                self.events.append({"t": _r(now), "task": label, "kind": kind,
                                    "detail": ev["detail"]})  # fmt: skip
        result = self.loop.last_result
        if self.on_cycle is not None and state.obs is not None and result is not None:
            labels = self.labels | dict(state.labels)
            self.on_cycle(Capture(now, state.cycle - 1, state.obs, result, labels))
        self._winners(state, now)
        if state.obs is not None:
            p = state.obs.pose
            if self._last_xy is not None:
                self.distance_m += math.hypot(p.x_m - self._last_xy[0], p.y_m - self._last_xy[1])
            self._last_xy = (p.x_m, p.y_m)
            if now >= self._next_trail:
                self.trail.append((now, p.x_m, p.y_m))
                self._next_trail = now + TRAIL_EVERY_S

    def _winners(self, state: CycleState, now: float) -> None:
        for resource in self.holders:
            held = state.holders.get(resource)
            if held == self.holders[resource]:
                continue
            self.holders[resource] = held
            label = state.label_of(held[0]) if held else None
            kind = None if held is None else self._kind(held[1])
            self.timeline.append(
                {
                    "t": _r(now),
                    "resource": resource,
                    "task": label,
                    "behavior": kind,
                    "behavior_id": held[1] if held else None,
                }
            )
            self.winners[resource].append((now, None if held is None else f"{kind} {label}"))

    def _kind(self, behavior_id: str) -> str:
        kind = self._kinds.get(behavior_id)
        if kind is None:
            kind = behavior_id
            for task in self.loop.arbiter.tasks.values():
                for _, b in task.leaves():
                    if b.id == behavior_id:
                        kind = b.kind
            self._kinds[behavior_id] = kind
        return kind
