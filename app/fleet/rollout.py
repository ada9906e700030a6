"""A robot's plan re-ordered by its own arbiter: :func:`app.plus.predict_schedule` over
the plan's stops.

When no cheap insertion fits a new task, the robot asks what its arbiter would do with the
whole set: ``predict_schedule`` rolls its auction forward in imagination (serve the winner,
drop what is late, bid again from there), with ABBRA-plus's look-ahead and with the paper's
equations. Service time is folded into the travel between stops (leaving ``a`` for ``b``
takes ``service[a] + travel(a, b)``), so the predicted arrivals are exact.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from app.fleet.routes import Point, Travel, VisitLike
from app.plus import predict_schedule

#: The arbiter rules whose rollouts are tried, in this order.
RULES = ("plus", "paper")


def rollout_orders(
    start: Point, t0: float, seq: Sequence[VisitLike], travel: Travel
) -> Iterator[list[int]]:
    """The orders (indices into ``seq``) the arbiter's rollouts give, fewest dropped first
    (then least travel); a rollout drops late stops, so an order may be shorter."""
    n = len(seq)
    time_left = np.array([travel(start, v.point) for v in seq], dtype=np.float64)
    deadline = np.array([v.deadline for v in seq], dtype=np.float64)
    deadline = np.where(np.isinf(deadline), np.nan, deadline)
    between = np.zeros((n, n))
    for i, a in enumerate(seq):
        for j, b in enumerate(seq):
            if i != j:
                between[i, j] = a.service + travel(a.point, b.point)
    ids = [str(i) for i in range(n)]
    runs = [
        predict_schedule(t0, ids, time_left, deadline, between, start=t0, rule=rule)
        for rule in RULES
    ]
    runs.sort(key=lambda s: (len(s.missed), s.travel_s))
    seen: set[tuple[int, ...]] = set()
    for s in runs:
        key = tuple(int(t) for t in s.order)
        if key not in seen:
            seen.add(key)
            yield list(key)
