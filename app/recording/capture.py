"""From what a headless scenario cycle left behind to a :class:`~app.recording.frame.Frame`.

The runner hands the recorder a :class:`Capture` (references only: the observation, the
step's result, the task labels); :func:`to_frame` runs on the writer thread and reads them
into plain values. Each resource's :class:`~app.arbiter.AuctionRecord` carries the round's
input and outcome, so ``/arbiter/input`` holds exactly what the decision read.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from app.arbiter import StepResult
from app.recording.cycles import auction_message, round_message
from app.recording.frame import Frame, Scan
from app.robot.driver import Observation


@dataclass(frozen=True, slots=True)
class Capture:
    t: float
    cycle: int
    obs: Observation
    result: StepResult
    labels: Mapping[str, str]
    """Task id -> label (grows as tasks arrive; read on the writer thread)."""


def to_frame(c: Capture) -> Frame:
    p = c.obs.pose
    r = c.obs.ranges
    scan = Scan(tuple(r.angles_rad), tuple(r.ranges_m)) if r.ranges_m else None

    def label(task_id: str | None) -> str | None:
        return None if task_id is None else c.labels.get(task_id, task_id)

    records = c.result.auctions.values()
    auctions = [auction_message(rec, label) for rec in records]
    rounds = [m for rec in records if (m := round_message(rec)) is not None]
    events = [
        {"kind": e.kind.value, "task_id": e.task, "task": label(e.task), "goal": e.goal,
         "behavior": e.behavior, "resource": e.resource, "detail": e.detail}
        for e in c.result.events
    ]  # fmt: skip
    return Frame(c.t, c.cycle, (p.x_m, p.y_m, p.heading_rad), scan, auctions, events, rounds)
