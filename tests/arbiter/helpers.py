"""Scripted behaviors for arbiter tests: the snapshot says what each one bids and whether done.

A snapshot is a plain dict: ``dist`` maps behavior id to the distance it bids with (absent:
it sits out), ``tl`` to its time left (default: its distance at 1 m/s), ``done`` is the set
of behavior ids whose goal state holds, ``boom`` the ids whose hooks raise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from app.arbiter import Behavior, Goal, GoalStatus, Metric, Offer
from app.arbiter.behavior import BatchOffer


def snap(
    dist: dict[str, float] | None = None,
    done: Sequence[str] = (),
    tl: dict[str, float] | None = None,
    boom: dict[str, str] | None = None,
) -> dict[str, Any]:
    return {"dist": dist or {}, "done": set(done), "tl": tl or {}, "boom": boom or {}}


class Probe(Behavior):
    """Bids ``distance`` (lower is better) from the snapshot and logs its lifecycle."""

    def __init__(self, id: str, resource: str = "drive", *, prerequisites: Sequence[Goal] = ()):
        super().__init__(id, resource, kind="probe", prerequisites=prerequisites)
        self.log: list[tuple[str, float]] = []

    def _maybe_raise(self, s: dict[str, Any], where: str) -> None:
        if s["boom"].get(self.id) == where:
            raise RuntimeError(f"{self.id} broke in {where}")

    def offer(self, snapshot: Any, now: float) -> Offer | None:
        self._maybe_raise(snapshot, "offer")
        d = snapshot["dist"].get(self.id)
        if d is None:
            return None
        return Offer([Metric("distance", d)], time_left=snapshot["tl"].get(self.id, d))

    def command(self, snapshot: Any, now: float) -> Any:
        self._maybe_raise(snapshot, "command")
        return f"{self.id}@{now:g}"

    def done(self, snapshot: Any, now: float) -> bool:
        self._maybe_raise(snapshot, "done")
        return self.id in snapshot["done"]

    def awarded(self, now: float) -> None:
        self.log.append(("awarded", now))
        if getattr(self, "raise_on_award", False):
            raise RuntimeError("awarded hook broke")

    def preempted(self, now: float) -> None:
        self.log.append(("preempted", now))

    def retired(self, why: GoalStatus, now: float) -> None:
        self.log.append((f"retired:{why.value}", now))


class BatchProbe(Probe):
    """The same bids as :class:`Probe`, made in columns for all instances at once."""

    calls = 0

    @classmethod
    def offer_batch(cls, behaviors: Sequence[Behavior], snapshot: Any, now: float) -> BatchOffer:
        BatchProbe.calls += 1
        if snapshot.get("batch_boom"):
            raise RuntimeError("batch hook broke")
        dist = snapshot["dist"]
        d = np.array([dist.get(b.id, np.nan) for b in behaviors], dtype=float)
        tl = np.array([snapshot["tl"].get(b.id, dist.get(b.id, 0.0)) for b in behaviors])
        return BatchOffer({"distance": d}, time_left=tl, bidding=~np.isnan(d))

    @classmethod
    def done_batch(cls, behaviors: Sequence[Behavior], snapshot: Any, now: float) -> Any:
        return np.array([b.id in snapshot["done"] for b in behaviors], dtype=bool)


def kinds(events: Sequence[Any]) -> list[str]:
    """Events as ``kind:task`` strings, in order."""
    return [f"{e.kind.value}:{e.task}" for e in events]
