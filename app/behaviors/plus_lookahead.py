"""ABBRA-plus bidding on the robot: :class:`app.plus.rule.PlusRule` fed by the library.

The plus rule (see :mod:`app.plus.levels`) needs, for the bidders on the drive, where each
one is going and the travel times *between* those places. The behavior library knows both:
a goto (and a known visit, an approach, a carry) drives to a fixed target, a seen ``find`` or
unknown visit to its sighting; an unseen search has no location, so it keeps the paper's
level. Travel between two places is the true path length through the cached per-goal
distance fields when the map is known, the straight line otherwise, over the nominal speed.

What the library adds to the generic rule:

* the look-ahead times are the *plain* estimates (path over speed, what the drop policy
  judges) with a small margin for turning and speeding up (:data:`LOOKAHEAD_MARGIN`,
  :data:`LEG_OVERHEAD_S`), not the ``time_left`` a bid carries, whose reserve
  (:data:`app.behaviors.drive.TIME_RESERVE`) would make tight but feasible tasks look lost;
  a task that fits only without the margin counts as just fitting;
* every located bid joins the look-ahead, with or without a deadline (a task without one
  can still lure the robot away from one that has it); tasks already out of time and
  unlocated searches keep the paper's level;
* ``applies`` selects the bids of tasks with ``TaskSpec.bidding == "plus"``; with none of
  them in a round the paper's levels come back unchanged.

:func:`library_lookahead` is the library's look-ahead and :func:`install_plus` puts the
rule on an arbiter's drive mutex; the service runtime and the
scenario runner call it as soon as a task bids ``plus``, never otherwise, so the paper path
stays exactly as it was.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from app.arbiter.column_auction import BidArrays, FloatArray
from app.behaviors.drive import TIME_RESERVE
from app.plus.levels import UNREACHABLE_S, PlusConfig
from app.plus.rule import IntArray, Lookahead, PlusRule
from app.robot.driver import DRIVE

if TYPE_CHECKING:
    from app.arbiter.arbiter import Arbiter
    from app.behaviors.navigation import DistanceOracle

Point = tuple[float, float]

#: Share added to every travel time of the look-ahead: the robot is slower than path / speed.
LOOKAHEAD_MARGIN = 0.15
#: Seconds added per leg of the look-ahead (turning round, speeding up, arriving).
LEG_OVERHEAD_S = 1.5

#: Point-to-point travel times kept before the cache starts afresh.
TRAVEL_CACHE_SIZE = 200_000

#: Where a drive bidder is going, or ``None``.
Locator = Callable[[str], Point | None]


class TravelTimes:
    """Seconds between places: the true path length through the oracle's cached per-goal
    distance fields (the map is static, so each pair is looked up once and kept), the
    straight line without a map, over the nominal speed; ``inf`` where the map does not
    connect them. The last matrix is kept too: bidder sets rarely change between cycles."""

    def __init__(self, oracle: DistanceOracle, max_speed_mps: float) -> None:
        self.oracle = oracle
        self.max_speed_mps = max_speed_mps
        self._pairs: dict[tuple[Point, Point], float] = {}
        self._last: tuple[tuple[Point, ...], FloatArray] | None = None

    def seconds(self, a: Point, b: Point) -> float:
        key = (a, b)
        found = self._pairs.get(key)
        if found is None:
            if len(self._pairs) >= TRAVEL_CACHE_SIZE:
                self._pairs.clear()
            found = self.oracle.travel_m(a, b) / self.max_speed_mps
            self._pairs[key] = found
        return found

    def matrix(self, points: Sequence[Point]) -> FloatArray:
        # to the map's 0.1 m: a sighting's running estimate must not defeat the caches
        key = tuple((round(x, 1), round(y, 1)) for x, y in points)
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        n = len(key)
        m = np.zeros((n, n))
        for i, a in enumerate(key):
            for j, b in enumerate(key):
                if i != j:
                    m[i, j] = self.seconds(a, b)
        m.setflags(write=False)
        self._last = (key, m)
        return m


def library_lookahead(
    locate: Locator, between: Callable[[Sequence[Point]], FloatArray]
) -> Lookahead:
    """The look-ahead of the library's drive bids (see the module docstring): located rows
    still in time, their plain estimates and the travel times between their goals, each
    with :data:`LOOKAHEAD_MARGIN` and :data:`LEG_OVERHEAD_S`."""

    def lookahead(arrays: BidArrays, now: float) -> tuple[IntArray, FloatArray, FloatArray]:
        rows: list[int] = []
        points: list[Point] = []
        plain: list[float] = []
        deadline = arrays.deadline
        # the library's drive bids carry their plain estimate plus the reserve
        plain_s = arrays.time_left / (1.0 + TIME_RESERVE)
        for i, b in enumerate(arrays.behaviors):
            point = locate(b)
            est = float(plain_s[i])
            if point is None or not math.isfinite(est):
                continue
            dl = float(deadline[i])
            if dl == dl and now + est > dl:
                continue  # already out of time: nothing left to protect
            rows.append(i)
            points.append(point)
            plain.append(est)
        idx = np.asarray(rows, dtype=np.int64)
        if not rows:
            return idx, np.zeros(0), np.zeros((0, 0))
        sub = np.asarray(between(points), dtype=np.float64)
        sub = np.where(
            np.isfinite(sub), sub * (1.0 + LOOKAHEAD_MARGIN) + LEG_OVERHEAD_S, UNREACHABLE_S
        )
        np.fill_diagonal(sub, 0.0)
        dl_rows = deadline[idx]
        tl = np.asarray(plain, dtype=np.float64) * (1.0 + LOOKAHEAD_MARGIN) + LEG_OVERHEAD_S
        tl = np.where(np.isnan(dl_rows), tl, np.minimum(tl, dl_rows - now))
        return idx, tl, sub

    return lookahead


def install_plus(
    arbiter: Arbiter,
    locate: Locator,
    between: Callable[[Sequence[Point]], FloatArray],
    applies: Callable[[str], bool],
    *,
    resource: str = DRIVE,
    config: PlusConfig | None = None,
) -> PlusRule | None:
    """Make ``arbiter``'s ``resource`` mutex bid the plus way (``None``: no such mutex)."""
    mutex = arbiter.mutexes.get(resource)
    if mutex is None:
        return None
    if isinstance(mutex.rule, PlusRule):
        return mutex.rule
    rule = PlusRule(library_lookahead(locate, between), config, applies=applies)
    mutex.rule = rule
    return rule
