"""A recorded round input and its re-decision: what ``abbra replay`` runs again.

A round is a pure function of what it read: the time ``now``, the resource, the incumbent
(ties go to it), the bidding rule, and every bid (behavior, task, metrics, deadline,
time left, start). :class:`RoundInput` is that record in JSON-able form and
:func:`redecide` runs the paper's auction (``app.arbiter.auction``, eqs. 5-7) on it again.
A round under another rule (``plus``) carries the rule's name; :func:`redecide` answers
:data:`UNSUPPORTED` for rules it cannot run, and replay counts those rounds apart.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from app.arbiter import Bid, Metric, auction

UNSUPPORTED = object()
"""What :func:`redecide` returns for a round whose rule it cannot run."""


@dataclass(frozen=True, slots=True)
class BidInput:
    """One bid exactly as the auction took it."""

    behavior: str
    task: str | None
    metrics: tuple[Metric, ...]
    deadline: float | None = None
    time_left: float | None = None
    start: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "behavior": self.behavior,
            "task": self.task,
            "metrics": [{"kind": m.kind, "value": m.value, "better": m.better}
                        for m in self.metrics],
            "deadline": self.deadline,
            "time_left": self.time_left,
            "start": self.start,
        }  # fmt: skip

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BidInput:
        return cls(
            behavior=str(d["behavior"]),
            task=d["task"],
            metrics=tuple(Metric(m["kind"], float(m["value"]), m["better"]) for m in d["metrics"]),
            deadline=d["deadline"],
            time_left=d["time_left"],
            start=d["start"],
        )

    def bid(self) -> Bid:
        return Bid(self.behavior, self.metrics, self.deadline, self.time_left, self.start)


@dataclass(frozen=True, slots=True)
class RoundInput:
    """Everything one resource's round read."""

    now: float
    resource: str
    incumbent: str | None
    bids: tuple[BidInput, ...]
    rule: str = "paper"
    params: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "now": self.now,
            "resource": self.resource,
            "incumbent": self.incumbent,
            "rule": self.rule,
            "params": dict(self.params),
            "bids": [b.to_dict() for b in self.bids],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RoundInput:
        return cls(
            now=float(d["now"]),
            resource=str(d["resource"]),
            incumbent=d["incumbent"],
            bids=tuple(BidInput.from_dict(b) for b in d["bids"]),
            rule=str(d.get("rule", "paper")),
            params=dict(d.get("params") or {}),
        )


def redecide(inp: RoundInput) -> Any:
    """The winner the round gives when run again, or :data:`UNSUPPORTED`."""
    if inp.rule != "paper":
        return UNSUPPORTED
    if not inp.bids:
        return None
    return auction([b.bid() for b in inp.bids], inp.now, incumbent=inp.incumbent).winner


def levels_of(inp: RoundInput) -> dict[str, tuple[float, dict[str, float]]] | None:
    """Each bid's (level, contributions) when run again; ``None`` for other rules."""
    if inp.rule != "paper" or not inp.bids:
        return None if inp.rule != "paper" else {}
    out = auction([b.bid() for b in inp.bids], inp.now, incumbent=inp.incumbent)
    return {b: (out.levels[b], out.contributions[b]) for b in out.levels}


def bids_from(bids: Sequence[Bid], tasks: Mapping[str, str | None]) -> tuple[BidInput, ...]:
    """Bid inputs from the arbiter's own :class:`Bid` objects (``tasks``: behavior -> task)."""
    return tuple(
        BidInput(b.behavior, tasks.get(b.behavior), tuple(b.metrics), b.deadline,
                 b.time_left, b.start)
        for b in bids
    )  # fmt: skip
