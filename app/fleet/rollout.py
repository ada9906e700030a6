"""A robot's plan re-ordered by its own arbiter: ABBRA-plus rollouts over the plan's stops.

When no cheap insertion fits a new task, the robot asks what its arbiter would do with the
whole set: :func:`app.arbiter.plus_plan.rollout` runs the plus auction forward in imagination
(serve the winner, drop what is late, bid again) with each look-ahead setting of
:data:`app.arbiter.plus_plan.PORTFOLIO`. Service time is folded into the travel between stops
(leaving ``a`` for ``b`` takes ``service[a] + travel(a, b)``), so arrivals are exact.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from app.arbiter.plus import PlusConfig
from app.arbiter.plus_plan import PORTFOLIO, rollout
from app.fleet.routes import Point, Travel, VisitLike


def rollout_orders(
    start: Point,
    t0: float,
    seq: Sequence[VisitLike],
    travel: Travel,
    portfolio: Sequence[PlusConfig] = PORTFOLIO,
) -> Iterator[list[int]]:
    """The orders (indices into ``seq``) the plus rollouts give, best first (fewest
    dropped, then least travel); a rollout drops late stops, so an order may be shorter."""
    n = len(seq)
    time_left = np.array([travel(start, v.point) for v in seq], dtype=np.float64)
    deadline = np.array([v.deadline for v in seq], dtype=np.float64)
    deadline = np.where(np.isinf(deadline), np.nan, deadline)
    between = np.zeros((n, n))
    for i, a in enumerate(seq):
        for j, b in enumerate(seq):
            if i != j:
                between[i, j] = a.service + travel(a.point, b.point)
    runs = [rollout(t0, time_left, deadline, between, t0, cfg) for cfg in portfolio]
    runs.sort(key=lambda r: (r.missed, r.travel))
    seen: set[tuple[int, ...]] = set()
    for r in runs:
        key = tuple(r.order)
        if key not in seen:
            seen.add(key)
            yield list(r.order)
