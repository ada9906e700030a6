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
from app.fleet.allocation import AwardRule, auction, reauction_neighbourhood, rebalance
from app.fleet.routes import EPS

#: The award rule ``abbra-fleet`` runs (measured in RESULTS.md, fleet benchmark).
FLEET_RULE = AwardRule()
#: Neighbourhood re-auctions after each batch of requests: offline, per task of the batch
#: (300 for Solomon 100); online, per batch (measured, RESULTS.md).
OFFLINE_ITERATIONS_PER_TASK = 3
ONLINE_ITERATIONS = 30
#: Online, the re-auctions also price each task's waiting (seconds of travel per second of
#: summed arrival time; measured, RESULTS.md): serving sooner keeps robots free and spread.
ONLINE_ETA_WEIGHT = 0.05


class AbbraFleetPolicy:
    name = "abbra-fleet"

    def __init__(
        self,
        rule: AwardRule = FLEET_RULE,
        *,
        local: bool = True,
        deep: bool = True,
        exchange: bool = True,
        iterations: int = ONLINE_ITERATIONS,
        per_task: int = 0,
        retry_iterations: int = 0,
        eta_weight: float = 0.0,
    ) -> None:
        self.rule = rule
        self.local = local
        self.deep = deep
        self.exchange = exchange
        self.iterations = iterations
        self.per_task = per_task
        self.retry_iterations = retry_iterations
        self.eta_weight = eta_weight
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
        if new:
            its = self.iterations + self.per_task * len(new)
        else:
            its = self.retry_iterations if fleet.pool else 0
        if not ((new and self.exchange) or its):
            return
        t0 = time.perf_counter()
        if self.exchange and new:
            plans, _ = rebalance(fleet.plans, fleet.tasks, fleet.now, travel_s)
            fleet.plans.update(plans)
        if its:
            self.events += 1
            plans, still = reauction_neighbourhood(
                fleet.plans,
                fleet.tasks,
                fleet.now,
                travel_s,
                unplaced=fleet.pool,
                iterations=its,
                seed=self.events,
                tidy=False,
                eta_weight=self.eta_weight,
            )
            fleet.plans.update(plans)
            fleet.pool[:] = still
        fleet.improve_ms.append((time.perf_counter() - t0) * 1e3)


class GreedyInsertionPolicy(AbbraFleetPolicy):
    name = "greedy-insertion"

    def __init__(self) -> None:
        super().__init__(
            AwardRule(regret=False), local=False, deep=False, exchange=False, iterations=0
        )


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
