"""From what a cycle left behind to a :class:`~app.recording.frame.Frame`.

The loop hands the recorder a :class:`Capture` (references only: the observation, the
step's result, the incumbents before the step, the bidding rule per resource, the task
labels); :func:`to_frame` runs on the writer thread and reads them into plain values.
The round inputs come from the arbiter's decided rounds (the bids exactly as the auction
took them), so ``abbra replay`` re-runs the same numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from app.arbiter import AuctionRecord, StepResult
from app.recording.frame import Frame, Message, Scan
from app.recording.rounds import RoundInput, bids_from
from app.robot.driver import Observation


@dataclass(frozen=True, slots=True)
class Capture:
    t: float
    cycle: int
    obs: Observation
    result: StepResult
    incumbents: Mapping[str, str | None]
    """Each mutex's holder as the step began (ties go to it)."""
    rules: Mapping[str, str]
    """Each resource's bidding rule: ``paper`` or ``plus``."""
    labels: Mapping[str, str]
    """Task id -> label (grows as tasks arrive; read on the writer thread)."""


def _outcome(record: AuctionRecord) -> Any:
    return getattr(record.bids, "_outcome", None)


def to_frame(c: Capture, bids_limit: int | None = None) -> Frame:
    p = c.obs.pose
    r = c.obs.ranges
    scan = Scan(tuple(r.angles_rad), tuple(r.ranges_m)) if r.ranges_m else None
    label = c.labels.get
    auctions: list[Message] = []
    rounds: list[Message] = []
    for resource, rec in c.result.auctions.items():
        bids = rec.bids if bids_limit is None else rec.top(bids_limit)
        auctions.append({
            "resource": resource,
            "winner": rec.winner,
            "task": label(rec.winner_task, rec.winner_task) if rec.winner_task else None,
            "bids": [{"behavior": b.behavior, "task": label(b.task, b.task),
                      "metrics": [{"kind": m.kind, "value": m.value, "better": m.better}
                                  for m in b.metrics],
                      "contributions": b.contributions, "level": b.level} for b in bids],
        })  # fmt: skip
        out = _outcome(rec)
        if out is None:
            inp = RoundInput(c.t, resource, c.incumbents.get(resource), (), c.rules[resource])
            rounds.append({"resource": resource, "input": inp.to_dict(), "winner": None})
            continue
        merged = out.merged
        tasks = {merged.ids[i]: merged.owner(i).task.id for i in range(len(merged))}
        inp = RoundInput(c.t, resource, c.incumbents.get(resource),
                         bids_from(merged.bids(), tasks), c.rules[resource])  # fmt: skip
        winner = None if out.index is None else merged.ids[out.index]
        rounds.append({"resource": resource, "input": inp.to_dict(), "winner": winner})
    events = [
        {"kind": e.kind.value, "task_id": e.task, "task": label(e.task, e.task), "goal": e.goal,
         "behavior": e.behavior, "resource": e.resource, "detail": e.detail}
        for e in c.result.events
    ]  # fmt: skip
    return Frame(c.t, c.cycle, (p.x_m, p.y_m, p.heading_rad), scan, auctions, events, rounds)
