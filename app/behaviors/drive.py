"""Behaviors that bid for the base (``drive``): go to a place, and keep off obstacles.

Every task behavior on the drive bids with **one** spatial metric, ``distance`` (lower is
better): the true path length when the map is known, the Euclidean distance otherwise. The
paper's phase-1 oscillation came from redundant spatial metrics (Euclidean distance *and* the
x and y differences); with one, the mutex's normalisation (eq. 6) ranks goals nearest first
and the ranking only changes when the geometry does. The time left they bid is the path
length over the nominal speed plus an equal reserve (see :data:`TIME_RESERVE`), which the
arbiter feeds to the temporal term (eq. 7); the plain estimate decides feasibility.

* :class:`GotoBehavior` — drive to a known (x, y) (``goto``, a ``visit`` of a marker whose
  position is known, the carrying leg of ``drop``, the approach leg of ``pick``). Follows the
  planned path when the map is known, else heads straight at it and reacts to walls.
* :class:`SafeAvoid` — the standing behavior: silent while the way is clear; when the range
  sensor reads an obstacle too close ahead it bids ``proximity`` (higher is better) and backs
  and turns away from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from app.arbiter import BatchOffer, Behavior, Metric, Offer
from app.behaviors.goal_distances import goal_distances, straight_distances
from app.behaviors.navigation import (
    ROBOT_RADIUS_M,
    PathFollower,
    ReactiveState,
    reactive_command,
)
from app.behaviors.snapshot import Snapshot
from app.robot.driver import DRIVE, DriveCommand

Point = tuple[float, float]

#: A goto is done when the robot's centre is this close to the target.
ARRIVE_M = 0.4
#: The time left a behavior *bids* is its plain estimate (path length / nominal speed) plus
#: this share of it in reserve. Eq. 7's temporal term then reaches 1 while the slack still
#: equals the reserve, so a critical task wins the base with time to spare rather than at the
#: last instant (when the other goals' distance terms may still outweigh it). Whether a task
#: still fits before its deadline (the drop policy) is judged on the plain estimate.
TIME_RESERVE = 1.0


#: A critical goto turns urgent once its slack is below this many times its plain estimate:
#: the moment its bid's own slack (with the reserve) reaches 0, where eq. 7 gives 1.
URGENT_SLACK = TIME_RESERVE


def bid_time_left(distance_m: float, snapshot: Snapshot) -> float:
    """The ``time_left`` a drive behavior bids for ``distance_m`` still to go."""
    return (1.0 + TIME_RESERVE) * distance_m / snapshot.max_speed_mps


class Navigator:
    """How one behavior drives to a point: path pursuit with a map, reaction without one."""

    def __init__(self) -> None:
        self.follower = PathFollower()
        self.reactive = ReactiveState()

    def reset(self) -> None:
        """A new start (the base was elsewhere meanwhile); where walls were met is kept."""
        self.reactive = ReactiveState(hits=self.reactive.hits)

    def command(self, snapshot: Snapshot, target: Point, now: float) -> DriveCommand:
        speed = snapshot.max_speed_mps
        if snapshot.map_known:
            cmd = self.follower.command(snapshot.oracle, snapshot.pose, target, now, speed)
            scan = snapshot.obs.ranges
            front = scan.min_range(0.4) if scan.ranges_m else math.inf
            if front < ROBOT_RADIUS_M + 0.1:
                cmd = DriveCommand(min(cmd.linear_mps, 0.1), cmd.angular_radps)
            return cmd
        return reactive_command(snapshot.pose, snapshot.obs.ranges, target, self.reactive, speed)

    def planned_path(self, snapshot: Snapshot, target: Point) -> list[Point]:
        if snapshot.map_known:
            return self.follower.current(snapshot.oracle, snapshot.pose, target, snapshot.now)
        return [(snapshot.pose.x_m, snapshot.pose.y_m), target]


class GotoBehavior(Behavior):
    """Drive to ``target``; bids ``distance`` and the time left to get there.

    ``when`` optionally gates bidding (e.g. a drop only carries while something is held).
    ``must_finish_by`` is the task's critical "finish by" deadline, if any: once the slack
    before it (deadline - now - plain estimate) falls below the estimate itself, the goto is
    *urgent* and bids its deadline alone, without the distance. Its level is then the temporal
    term by itself, above 1 with the reserve, so it takes the base from any nearer goal while
    it still has a full estimate of time in hand (otherwise eq. 5 averages the temporal term
    with a distance contribution, and a very near goal can hold the base until the deadline
    is lost). Urgency latches: the bid does not flip back.
    """

    urgent_marks: ClassVar[int] = 0
    """How many gotos turned urgent in :meth:`offer` (column tables then re-read)."""

    def __init__(
        self,
        id: str,
        target: Point,
        *,
        arrive_m: float = ARRIVE_M,
        kind: str = "goto",
        when: Callable[[Snapshot], bool] | None = None,
        must_finish_by: float | None = None,
    ) -> None:
        super().__init__(id, DRIVE, kind=kind)
        self.target = target
        self.arrive_m = arrive_m
        self.when = when
        self.must_finish_by = must_finish_by
        self.urgent = False
        self._nav: Navigator | None = None

    @property
    def nav(self) -> Navigator:
        """Made when first asked (it drives, or shows its path): most gotos only ever bid."""
        if self._nav is None:
            self._nav = Navigator()
        return self._nav

    def offer(self, snapshot: Snapshot, now: float) -> Offer | None:
        if self.when is not None and not self.when(snapshot):
            return None
        d = snapshot.distance_to(self.target)
        if not math.isfinite(d):
            return None  # unreachable from here: sit out rather than bid nonsense
        time_left = bid_time_left(d, snapshot)
        if self.must_finish_by is not None and not self.urgent:
            plain = d / snapshot.max_speed_mps
            self.urgent = self.must_finish_by - now - plain < URGENT_SLACK * plain
            GotoBehavior.urgent_marks += self.urgent  # column tables re-read the flags
        if self.urgent:
            return Offer([], time_left=time_left)
        return Offer([Metric("distance", d, "lower")], time_left=time_left)

    def estimate(self, snapshot: Any, now: float, offered: float | None) -> float:
        return self.estimate_s(snapshot)

    def estimate_s(self, snapshot: Snapshot) -> float:
        """Plain seconds to arrive: path length over nominal speed (what the drop policy uses)."""
        d = snapshot.distance_to(self.target)
        if not math.isfinite(d):
            d = snapshot.straight_to(self.target)
        return d / snapshot.max_speed_mps

    def command(self, snapshot: Snapshot, now: float) -> DriveCommand:
        return self.nav.command(snapshot, self.target, now)

    def done(self, snapshot: Snapshot, now: float) -> bool:
        return snapshot.straight_to(self.target) <= self.arrive_m

    def awarded(self, now: float) -> None:
        if self._nav is not None:
            self._nav.reset()

    def planned_path(self, snapshot: Snapshot) -> list[Point]:
        return self.nav.planned_path(snapshot, self.target)

    # -- many gotos at once: the same numbers as offer / done / estimate, in columns -----
    @classmethod
    def offer_batch(
        cls, behaviors: Sequence[Behavior], snapshot: Any, now: float
    ) -> BatchOffer | None:
        table = _GotoColumns.of(behaviors)
        if table is None:
            return None
        snap: Snapshot = snapshot
        d = goal_distances(snap.oracle, snap.pose, table.xs, table.ys, table.memo)[table.inverse]
        finite = np.isfinite(d)
        bidding = finite.copy()
        for i in table.gated:
            gate = behaviors[i].when  # type: ignore[attr-defined]
            bidding[i] = bool(finite[i]) and bool(gate(snap))
        speed = snap.max_speed_mps
        with np.errstate(invalid="ignore"):
            time_left = np.where(finite, (1.0 + TIME_RESERVE) * d / speed, 0.0)
            plain = d / speed
            urgent = table.urgent_flags(behaviors)
            newly = bidding & table.finish_by & ~urgent
            newly &= table.must_finish_by - now - plain < URGENT_SLACK * plain
        for i in np.flatnonzero(newly).tolist():
            behaviors[i].urgent = True  # type: ignore[attr-defined]
        urgent = table.urgent = urgent | newly
        straight = straight_distances(snap.pose, table.xs, table.ys, table.memo)[table.inverse]
        return BatchOffer(
            {"distance": np.where(urgent, np.nan, d)},
            time_left=time_left,
            bidding=bidding,
            estimate=np.where(finite, d, straight) / speed,
        )

    @classmethod
    def done_batch(cls, behaviors: Sequence[Behavior], snapshot: Any, now: float) -> Any:
        table = _GotoColumns.of(behaviors)
        if table is None:
            return super().done_batch(behaviors, snapshot, now)
        straight = straight_distances(snapshot.pose, table.xs, table.ys, table.memo)
        return straight[table.inverse] <= table.arrive_m


class _GotoColumns:
    """The targets and settings of a group of gotos, as columns (one per distinct target).

    Kept in the group's ``memo`` (the arbiter's member list carries one while its
    membership stays the same), so they are built once, not every cycle.
    """

    def __init__(self, behaviors: Sequence[GotoBehavior]) -> None:
        points = [b.target for b in behaviors]
        unique = list(dict.fromkeys(points))
        where = {p: i for i, p in enumerate(unique)}
        self.xs = np.array([p[0] for p in unique], dtype=np.float64)
        self.ys = np.array([p[1] for p in unique], dtype=np.float64)
        self.inverse = np.array([where[p] for p in points], dtype=np.intp)
        self.arrive_m = np.array([b.arrive_m for b in behaviors], dtype=np.float64)
        nan = math.nan
        self.must_finish_by = np.array(
            [nan if b.must_finish_by is None else b.must_finish_by for b in behaviors]
        )
        self.finish_by = ~np.isnan(self.must_finish_by)
        self.gated = [i for i, b in enumerate(behaviors) if b.when is not None]
        self.urgent = np.zeros(len(behaviors), dtype=np.bool_)
        self.marks = -1
        self.memo: dict[str, Any] = {}
        """Per-cycle and per-cell distances (:func:`goal_distances`)."""

    def urgent_flags(self, behaviors: Sequence[Behavior]) -> npt.NDArray[np.bool_]:
        """Each goto's ``urgent`` (read again only when one turned urgent on its own)."""
        if self.marks != GotoBehavior.urgent_marks:
            self.marks = GotoBehavior.urgent_marks
            self.urgent = np.array([b.urgent for b in behaviors], dtype=np.bool_)  # type: ignore[attr-defined]
        return self.urgent

    @classmethod
    def of(cls, behaviors: Sequence[Behavior]) -> _GotoColumns | None:
        memo: dict[object, Any] | None = getattr(behaviors, "memo", None)
        found = None if memo is None else memo.get(cls)
        if found is None:
            if not all(isinstance(b, GotoBehavior) for b in behaviors):
                return None
            found = cls(behaviors)  # type: ignore[arg-type]
            if memo is not None:
                memo[cls] = found
        return found


class SafeAvoid(Behavior):
    """Takes the base when an obstacle is too close ahead; otherwise does not bid."""

    def __init__(self, id: str = "safe-avoid", *, trigger_m: float = ROBOT_RADIUS_M + 0.08):
        super().__init__(id, DRIVE, kind="safe-avoid")
        self.trigger_m = trigger_m
        self.release_m = trigger_m + 0.12
        self._active = False

    def _front(self, snapshot: Snapshot) -> float:
        scan = snapshot.obs.ranges
        return scan.min_range(0.6) if scan.ranges_m else math.inf

    def offer(self, snapshot: Snapshot, now: float) -> Offer | None:
        front = self._front(snapshot)
        limit = self.release_m if self._active else self.trigger_m
        self._active = front < limit
        if not self._active:
            return None
        closeness = max(1e-3, limit - front) / limit
        return Offer([Metric("proximity", closeness, "higher")], time_left=0.0)

    def command(self, snapshot: Snapshot, now: float) -> DriveCommand:
        scan = snapshot.obs.ranges
        left = min(
            (r for a, r in zip(scan.angles_rad, scan.ranges_m, strict=True) if 0.0 < a < 1.6),
            default=scan.max_range_m,
        )
        right = min(
            (r for a, r in zip(scan.angles_rad, scan.ranges_m, strict=True) if -1.6 < a < 0.0),
            default=scan.max_range_m,
        )
        turn = -1.0 if left < right else 1.0
        return DriveCommand(linear_mps=-0.1, angular_radps=1.2 * turn)
