"""One robot's route as plain arithmetic: arrival times, cheapest feasible insertion, and
local improvement that never makes an on-time task late.

A route starts where the robot will next be free (``start`` at time ``t0``: the end of the
task it is doing now, or where it stands), visits its stops in order and, for the travel
figure only, returns to ``home`` (``None``: no return leg). Speed is folded into the
``travel`` function (seconds between two points). A stop is *on time* when the robot
arrives by its deadline (the latest start of its service, as in Solomon's instances; with
no service time that is the completion); the robot never waits (no ready times).

Every move here keeps the route *safe*: no stop that is on time before the move is late
after it. Stops already late (a route handed over after a slow robot) do not block moves;
:mod:`app.fleet.allocation` re-auctions them. Pure Python, no I/O, no clock: ``O(n)`` per
insertion check (suffix minimum of the slack), ``O(n^2)`` move deltas per improvement pass
with an ``O(n)`` check for the improving ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

Point = tuple[float, float]
#: Seconds from one point to another (travel time at the robot's speed).
Travel = Callable[[Point, Point], float]

#: Arrivals within this of a deadline count as on time (float noise).
EPS = 1e-6
INF = math.inf


def euclidean(speed: float = 1.0) -> Travel:
    """Straight-line travel time at ``speed`` (the benchmark's robots)."""
    if not speed > 0:
        raise ValueError(f"speed must be positive, got {speed!r}")
    if speed == 1.0:
        return math.dist
    return lambda a, b: math.dist(a, b) / speed


class VisitLike(Protocol):
    """Anything with a point, a deadline and a service time (a :class:`Visit`, a fleet
    :class:`~app.fleet.schedule.Task`)."""

    @property
    def point(self) -> Point: ...
    @property
    def deadline(self) -> float: ...
    @property
    def service(self) -> float: ...


@dataclass(frozen=True, slots=True)
class Visit:
    """What a route needs of a task: where, by when it must be reached, how long it takes."""

    point: Point
    deadline: float = INF
    service: float = 0.0


def arrivals(start: Point, t0: float, seq: Sequence[VisitLike], travel: Travel) -> list[float]:
    """Arrival time at every stop of ``seq`` leaving ``start`` at ``t0``."""
    out: list[float] = []
    t = t0
    prev = start
    for v in seq:
        t += travel(prev, v.point)
        out.append(t)
        t += v.service
        prev = v.point
    return out


def route_travel(
    start: Point, seq: Sequence[VisitLike], travel: Travel, home: Point | None
) -> float:
    """Distance (time at speed 1) from ``start`` through ``seq`` (and back ``home``)."""
    total = 0.0
    prev = start
    for v in seq:
        total += travel(prev, v.point)
        prev = v.point
    if home is not None:
        total += travel(prev, home)
    return total


def late_mask(arrive: Sequence[float], seq: Sequence[VisitLike]) -> list[bool]:
    return [a > v.deadline + EPS for a, v in zip(arrive, seq, strict=True)]


@dataclass(frozen=True, slots=True)
class Insertion:
    """The best safe place for a new stop in a route."""

    position: int
    """Index in the stop list the new stop takes (0: first, right after ``start``)."""
    arrive: float
    """Predicted arrival at the new stop."""
    marginal_travel: float
    """Travel added by the detour (the return leg ``home`` included)."""
    min_slack: float
    """Smallest deadline slack over the on-time stops after the insertion (``inf``: none)."""


def best_insertion(
    start: Point,
    t0: float,
    seq: Sequence[VisitLike],
    x: VisitLike,
    travel: Travel,
    home: Point | None,
    *,
    arrive: Sequence[float] | None = None,
    suffix: Sequence[float] | None = None,
) -> Insertion | None:
    """Cheapest place for ``x`` that keeps ``x`` and every on-time stop on time, or ``None``.

    Ties on travel go to the earlier place (an earlier completion for the newcomer).
    """
    arr = arrive if arrive is not None else arrivals(start, t0, seq, travel)
    n = len(seq)
    suff = suffix if suffix is not None else slack_suffix(arr, seq)
    best: Insertion | None = None
    prefix = INF
    prev = start
    leave = t0
    xp, xdl, xs = x.point, x.deadline + EPS, x.service
    for k in range(n + 1):
        if leave > xdl:
            break  # every later place is later still
        d_in = travel(prev, xp)
        at_x = leave + d_in
        if at_x <= xdl:
            if k < n:
                d_out = travel(xp, seq[k].point)
                old = arr[k] - leave  # the leg prev -> seq[k] as the plan has it
                extra = d_in + d_out - old
                delay = extra + xs
                ok = delay <= suff[k] + EPS
                after = suff[k] - delay
            else:
                ok = True
                back = travel(xp, home) - travel(prev, home) if home is not None else 0.0
                extra = d_in + back
                after = INF
            if ok and (best is None or extra < best.marginal_travel - 1e-9):
                mins = min(prefix, x.deadline - at_x, after)
                best = Insertion(k, at_x, extra, mins)
        if k < n:
            v = seq[k]
            a_k = arr[k]
            if a_k <= v.deadline + EPS:
                prefix = min(prefix, v.deadline - a_k)
            prev = v.point
            leave = a_k + v.service
    return best


def min_slack(start: Point, t0: float, seq: Sequence[VisitLike], travel: Travel) -> float:
    arr = arrivals(start, t0, seq, travel)
    return min((v.deadline - a for a, v in zip(arr, seq, strict=True)), default=INF)


def _safe(
    start: Point, t0: float, seq: Sequence[VisitLike], travel: Travel, protect: Sequence[bool]
) -> bool:
    """Whether every stop flagged in ``protect`` (by position in ``seq``) is on time."""
    t = t0
    prev = start
    for v, keep in zip(seq, protect, strict=True):
        t += travel(prev, v.point)
        if keep and t > v.deadline + EPS:
            return False
        t += v.service
        prev = v.point
    return True


def improve(
    start: Point,
    t0: float,
    seq: Sequence[VisitLike],
    travel: Travel,
    home: Point | None,
    *,
    max_passes: int = 8,
    segment: int = 3,
) -> list[int]:
    """A shorter safe order of ``seq`` (as indices into it): or-opt (move a run of up to
    ``segment`` stops elsewhere, either way round) and 2-opt (reverse a run), first
    improvement, until a pass finds nothing or ``max_passes`` passes ran."""
    order = list(range(len(seq)))
    n = len(order)
    if n < 2:
        return order
    on_time = [not late for late in late_mask(arrivals(start, t0, seq, travel), seq)]
    pts = [start, *(v.point for v in seq)]
    end = home
    # D[i][j] over nodes 0 = start, 1..n = stops, n + 1 = home (0 cost when no home)
    size = n + 2
    dm = [[0.0] * size for _ in range(size)]
    for i in range(n + 1):
        for j in range(1, n + 1):
            if i != j:
                dm[i][j] = travel(pts[i], pts[j])
        if end is not None:
            dm[i][n + 1] = travel(pts[i], end)

    def check(cand: list[int]) -> bool:
        return _safe(start, t0, [seq[i] for i in cand], travel, [on_time[i] for i in cand])

    for _ in range(max_passes):
        improved = False
        # 2-opt: reverse route[i..j]
        for i in range(n - 1):
            for j in range(i + 1, n):
                a = 0 if i == 0 else order[i - 1] + 1
                b = order[i] + 1
                c = order[j] + 1
                d = n + 1 if j == n - 1 else order[j + 1] + 1
                delta = dm[a][c] + dm[b][d] - dm[a][b] - dm[c][d]
                if delta < -1e-9:
                    cand = order[:i] + order[i : j + 1][::-1] + order[j + 1 :]
                    if check(cand):
                        order = cand
                        improved = True
        # or-opt: move route[i:i+L] between route[k-1] and route[k]
        for length in range(1, min(segment, n - 1) + 1):
            i = 0
            while i + length <= n:
                a = 0 if i == 0 else order[i - 1] + 1
                s0 = order[i] + 1
                s1 = order[i + length - 1] + 1
                b = n + 1 if i + length == n else order[i + length] + 1
                gain = dm[a][s0] + dm[s1][b] - dm[a][b]
                rest = order[:i] + order[i + length :]
                moved = False
                for k in range(len(rest) + 1):
                    if k == i:
                        continue
                    p = 0 if k == 0 else rest[k - 1] + 1
                    q = n + 1 if k == len(rest) else rest[k] + 1
                    base = dm[p][q]
                    fwd = dm[p][s0] + dm[s1][q] - base
                    rev = dm[p][s1] + dm[s0][q] - base if length > 1 else INF
                    seg = order[i : i + length]
                    for cost, piece in ((fwd, seg), (rev, seg[::-1])):
                        if cost < gain - 1e-9:
                            cand = rest[:k] + piece + rest[k:]
                            if check(cand):
                                order = cand
                                improved = moved = True
                                break
                    if moved:
                        break
                if not moved:
                    i += 1
        if not improved:
            break
    return order


def slack_suffix(arr: Sequence[float], seq: Sequence[VisitLike]) -> list[float]:
    """Suffix minimum of the slack of the on-time stops (late ones do not constrain)."""
    n = len(seq)
    suff = [INF] * (n + 1)
    for i in range(n - 1, -1, -1):
        a, v = arr[i], seq[i]
        s = v.deadline - a if a <= v.deadline + EPS else INF
        suff[i] = min(s, suff[i + 1])
    return suff


@dataclass(frozen=True, slots=True)
class Route:
    """A robot's route for inter-route moves: start point and time, stops, home."""

    start: Point
    t0: float
    seq: Sequence[VisitLike]
    home: Point | None


def best_tail_swap(a: Route, b: Route, travel: Travel) -> tuple[float, int, int] | None:
    """2-opt*: the best exchange of tails ``a.seq[:i] + b.seq[j:]`` / ``b.seq[:j] +
    a.seq[i:]`` that keeps every on-time stop on time, as ``(travel saved, i, j)``, or
    ``None`` when none saves travel. ``O(len(a) * len(b))`` with ``O(1)`` checks (a tail
    moved to another route only shifts in time, so its suffix slack decides)."""
    arr_a = arrivals(a.start, a.t0, a.seq, travel)
    arr_b = arrivals(b.start, b.t0, b.seq, travel)
    sa, sb = slack_suffix(arr_a, a.seq), slack_suffix(arr_b, b.seq)
    na, nb = len(a.seq), len(b.seq)
    # per cut: the point and departure time before it, and the point after it
    last_a = [a.start] + [v.point for v in a.seq]
    dep_a = [a.t0] + [t + v.service for t, v in zip(arr_a, a.seq, strict=True)]
    last_b = [b.start] + [v.point for v in b.seq]
    dep_b = [b.t0] + [t + v.service for t, v in zip(arr_b, b.seq, strict=True)]

    def leg(p: Point, q: Point | None) -> float:
        return 0.0 if q is None else travel(p, q)

    best: tuple[float, int, int] | None = None
    for i in range(na + 1):
        pa = last_a[i]
        nxt_a = a.seq[i].point if i < na else None
        old_a = leg(pa, nxt_a if i < na else a.home)
        for j in range(nb + 1):
            if (i == na and j == nb) or (i == 0 and j == 0):
                continue
            nxt_b = b.seq[j].point if j < nb else None
            pb = last_b[j]
            old = old_a + leg(pb, nxt_b if j < nb else b.home)
            new = leg(pa, nxt_b if j < nb else a.home) + leg(pb, nxt_a if i < na else b.home)
            if a.home != b.home:  # the tails' last legs change homes too
                new += _home_shift(a, b, i, j, travel)
            gain = old - new
            if gain <= 1e-6 or (best is not None and gain <= best[0]):
                continue
            if j < nb and dep_a[i] + travel(pa, b.seq[j].point) - arr_b[j] > sb[j] + EPS:
                continue
            if i < na and dep_b[j] + travel(pb, a.seq[i].point) - arr_a[i] > sa[i] + EPS:
                continue
            best = (gain, i, j)
    return best


def _home_shift(a: Route, b: Route, i: int, j: int, travel: Travel) -> float:
    """Extra travel when the tails swapped carry their last legs to the other home."""
    na, nb = len(a.seq), len(b.seq)
    extra = 0.0
    if i < na:  # a's tail now ends at b's home
        end = a.seq[-1].point
        extra += (0.0 if b.home is None else travel(end, b.home)) - (
            0.0 if a.home is None else travel(end, a.home)
        )
    if j < nb:
        end = b.seq[-1].point
        extra += (0.0 if a.home is None else travel(end, a.home)) - (
            0.0 if b.home is None else travel(end, b.home)
        )
    return extra
