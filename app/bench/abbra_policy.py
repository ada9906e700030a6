"""The paper's auction as a TSPTW policy, run every cycle through the real :class:`Arbiter`.

Each customer node becomes a task (a :class:`~app.arbiter.Goal`) with one behavior on the
``drive`` resource. Every cycle the behavior bids its travel time as the ``distance``
metric (eq. 6) and, with ``time_left`` = that travel time (speed 1), the temporal term of
eq. 7 against its critical deadline. The arbiter's drop policy ends a task as ``missed``
as soon as its estimate no longer fits before its deadline (paper phase 3), and the
mutex awards the drive to the highest activation level (eq. 5). The winner's command is
the node to head for.

With ``bidding="plus"`` the drive mutex bids with :class:`app.plus.rule.PlusRule`
instead of eqs. 5-7 (same bids, plus the travel times between task locations): ABBRA-plus
on the benchmark is the same rule, through the same arbiter, as on the robot.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from app.arbiter import (
    Arbiter,
    BatchOffer,
    Behavior,
    EventKind,
    Goal,
    Metric,
    Offer,
    TimeConstraint,
)
from app.arbiter.goal import Constraint, LatePolicy
from app.bench.instances import FloatArray
from app.bench.sim import Decision, IntArray, View
from app.plus.levels import PlusConfig
from app.plus.rule import install


class VisitNode(Behavior):
    """Bids to drive to one node: distance = travel time from the robot, time_left = same."""

    def __init__(self, node: int, speed: float = 1.0) -> None:
        super().__init__(f"visit:{node}", "drive", kind="visit")
        self.node = node
        self.speed = speed

    def offer(self, snapshot: Any, now: float) -> Offer | None:
        view: View = snapshot
        d = float(view.times[self.node])
        return Offer(metrics=(Metric("distance", d, "lower"),), time_left=d / self.speed)

    def command(self, snapshot: Any, now: float) -> Any:
        return self.node

    def done(self, snapshot: Any, now: float) -> bool:
        view: View = snapshot
        return bool(view.done[self.node])

    # the same bids in columns: every pending customer is a goto-like task
    @classmethod
    def offer_batch(
        cls, behaviors: Sequence[Behavior], snapshot: Any, now: float
    ) -> BatchOffer | None:
        nodes, speed = _nodes(behaviors)
        d = snapshot.times[nodes]
        return BatchOffer({"distance": d}, time_left=d / speed)

    @classmethod
    def done_batch(cls, behaviors: Sequence[Behavior], snapshot: Any, now: float) -> Any:
        return snapshot.done[_nodes(behaviors)[0]]


def _nodes(behaviors: Sequence[Behavior]) -> tuple[IntArray, FloatArray]:
    """The node and speed columns of a group of visits (kept in the group's memo)."""
    memo: dict[object, Any] = getattr(behaviors, "memo", {})
    found = memo.get(VisitNode)
    if found is None:
        visits = [b for b in behaviors if isinstance(b, VisitNode)]
        nodes = np.array([b.node for b in visits], dtype=np.int64)
        found = memo[VisitNode] = (nodes, np.array([b.speed for b in visits]))
    return found


def visit_goal(node: int, deadline: float, requested: float) -> Goal:
    """The task for one customer: critical deadline, drop policy, finish-by reading."""
    return Goal(
        f"task:{node}",
        [VisitNode(node)],
        label=str(node),
        time=TimeConstraint(deadline, Constraint.CRITICAL, LatePolicy.DROP),
        start=requested,
    )


class ArbiterPolicy:
    """The arbiter as a policy; ``bidding`` is ``paper`` (eqs. 5-7) or ``plus``.

    ``plan`` and ``rollouts_per_round`` configure ABBRA-plus's reference plan (the
    benchmark runs every rollout of a re-plan at once, ``None``; the ablation has no plan).
    """

    drops_itself = True

    def __init__(
        self,
        bidding: str = "paper",
        config: PlusConfig | None = None,
        *,
        plan: bool = True,
        rollouts_per_round: int | None = None,
        name: str | None = None,
    ) -> None:
        self.name = name or ("abbra" if bidding == "paper" else "abbra-plus")
        self.config = config or PlusConfig()
        self.arbiter = Arbiter(resources=("drive",))
        self.known: set[int] = set()
        self.bidding = bidding
        self.plan = plan
        self.rollouts_per_round = rollouts_per_round
        self._rule_set = False

    def _install_plus(self, view: View) -> None:
        matrix = view.matrix
        node_of: dict[str, int] = {}

        def between(ids: Sequence[str]) -> FloatArray:
            for b in ids:
                if b not in node_of:
                    node_of[b] = int(b.split(":", 1)[1])
            nodes = np.array([node_of[b] for b in ids], dtype=np.int64)
            return matrix[np.ix_(nodes, nodes)]

        install(
            self.arbiter,
            between,
            config=self.config,
            plan=self.plan,
            rollouts_per_round=self.rollouts_per_round,
        )

    def decide(self, view: View) -> Decision:
        if self.bidding == "plus" and not self._rule_set:
            self._install_plus(view)
            self._rule_set = True
        if view.new_requests:
            for node in view.pending.tolist():
                if node not in self.known:
                    self.known.add(node)
                    self.arbiter.add(
                        visit_goal(node, float(view.deadline[node]), float(view.requested[node]))
                    )
        result = self.arbiter.step(view, view.now)
        dropped = tuple(
            int(e.task.split(":", 1)[1]) for e in result.events if e.kind is EventKind.MISSED
        )
        self.arbiter.remove_finished()
        target = result.commands.get("drive")
        return Decision(None if target is None else int(target), dropped)
