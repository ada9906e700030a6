"""The fleet benchmark's own policies: the fleet service's allocation and two baselines.

* ``abbra-fleet``: :func:`app.fleet.allocation.auction` over the new (and still unplaced)
  tasks, exactly as the fleet service runs it: every robot bids from its predicted
  schedule, the award rule picks, the receiving robot improves its route.
* ``greedy-insertion``: the classic baseline: each task in request order (deadline order
  within a batch) goes to the cheapest feasible insertion over all robots' routes; no
  regret, no route improvement.
* ``nearest``: a task waits until a robot is idle; the pool is served in deadline order,
  each task by the nearest idle robot that reaches it in time.
"""

from __future__ import annotations

import time
from dataclasses import replace

from app.bench.fleet_sim import Fleet, travel_s
from app.fleet.allocation import ONLINE, AwardRule, Replan, auction, replan
from app.fleet.routes import EPS


class AbbraFleetPolicy:
    """The fleet's allocation at every event: :func:`~app.fleet.allocation.auction` of the
    waiting tasks, then, after new requests, :func:`~app.fleet.allocation.replan` with
    ``settings`` (:data:`~app.fleet.allocation.ONLINE` or ``OFFLINE``)."""

    name = "abbra-fleet"

    def __init__(
        self,
        rule: AwardRule | None = None,
        *,
        local: bool = True,
        deep: bool = True,
        settings: Replan | None = ONLINE,
    ) -> None:
        self.rule = rule or (settings.rule if settings is not None else AwardRule())
        self.local = local
        self.deep = deep
        self.settings = settings
        self.events = 0

    def decide(self, fleet: Fleet, new: list[str]) -> None:
        if not new and not fleet.pool:
            return
        fresh = set(new)
        batch = sorted(fleet.pool, key=lambda t: (fleet.tasks[t].deadline, int(t)))
        tick = fleet.timer()

        def run(tasks: list[str], deep: bool) -> list[str]:
            res = auction(
                fleet.plans,
                [fleet.tasks[t] for t in tasks],
                fleet.tasks,
                fleet.now,
                travel_s,
                self.rule,
                local=self.local,
                deep=deep,
                on_award=lambda _t, _r: tick(),
            )
            fleet.plans.update(res.plans)
            return res.unplaced

        left = run(batch, False)
        if self.deep:  # new tasks nobody takes: make room, or let an arbiter reorder
            left = [t for t in left if t not in fresh] + [
                u for t in left if t in fresh for u in run([t], True)
            ]
        fleet.pool[:] = [t for t in fleet.pool if t in set(left)]
        if self.settings is None:
            return
        if new:
            settings = self.settings
        elif fleet.pool and self.settings.retry_iterations:  # a robot came free, tasks wait
            settings = replace(
                self.settings, exchange=False, iterations=self.settings.retry_iterations
            )
        else:
            return
        t0 = time.perf_counter()
        self.events += 1
        plans, still = replan(
            fleet.plans,
            fleet.tasks,
            fleet.now,
            travel_s,
            unplaced=fleet.pool,
            batch=len(new),
            settings=settings,
            seed=self.events,
        )
        fleet.plans.update(plans)
        fleet.pool[:] = still
        fleet.improve_ms.append((time.perf_counter() - t0) * 1e3)


class GreedyInsertionPolicy(AbbraFleetPolicy):
    name = "greedy-insertion"

    def __init__(self) -> None:
        super().__init__(AwardRule(regret=False), local=False, deep=False, settings=None)


class NearestPolicy:
    name = "nearest"

    def decide(self, fleet: Fleet, new: list[str]) -> None:
        idle = fleet.idle()
        if not idle or not fleet.pool:
            return
        tick = fleet.timer()
        left: list[str] = []
        for tid in sorted(fleet.pool, key=lambda t: (fleet.tasks[t].deadline, int(t))):
            t = fleet.tasks[tid]
            best: tuple[float, str] | None = None
            for rid in idle:
                p = fleet.plans[rid]
                d = travel_s(p.point, t.point)
                if fleet.now + d <= t.deadline + EPS and (best is None or (d, rid) < best):
                    best = (d, rid)
            if best is None:
                left.append(tid)
                continue
            rid = best[1]
            fleet.plans[rid] = replace(fleet.plans[rid], stops=(tid,))
            idle.remove(rid)
            tick()
            if not idle:
                break
        done = {s for p in fleet.plans.values() for s in p.stops}
        fleet.pool[:] = [t for t in fleet.pool if t not in done]
