"""PyVRP (hybrid genetic search, the state of the art for VRPTW) as a fleet policy.

Each solve sees the robots where they will next be free (a start depot per robot at that
point, the vehicle's earliest start = that instant; every route ends at the real depot)
and every task no robot has committed to: a client at the task's point with its service
time and ``tw_late`` = deadline, no ready time, no capacity, optional with a large prize
(:data:`PRIZE`, far above any route's length), so the search minimises missed tasks first
and travel second. PyVRP works in integers: times and distances are scaled by
:data:`SCALE`; durations round up and deadlines down, so a plan PyVRP finds feasible is
feasible in the benchmark's exact arithmetic.

``offline``: one solve at the first event with the time limit; the robots then follow the
routes. ``online``: a re-plan of everything not yet committed at every event that brings
new requests, each with the time limit. Each solve counts as one decision (its wall time
is the decision time of every award it makes). Seeded: the same seed gives the same run
(up to the wall-clock time limit).
"""

from __future__ import annotations

import math
from dataclasses import replace

from app.bench.fleet_sim import Fleet, travel_s

SCALE = 1000
#: Prize per visited task: any missed task costs more than all the driving there is.
PRIZE = 10**8


class PyVrpPolicy:
    name = "pyvrp"

    def __init__(self, seconds: float = 2.0, *, online: bool = False, seed: int = 1) -> None:
        self.seconds = seconds
        self.online = online
        self.seed = seed
        self.solved = False

    def decide(self, fleet: Fleet, new: list[str]) -> None:
        if not new or (self.solved and not self.online):
            return
        self.solved = True
        tick = fleet.timer()
        held = [t for p in fleet.plans.values() for t in p.stops]
        todo = held + list(fleet.pool)
        routes = self.solve(fleet, todo)
        planned = {t for r in routes.values() for t in r}
        for rid, p in fleet.plans.items():
            fleet.plans[rid] = replace(p, stops=tuple(routes.get(rid, ())))
        fleet.pool[:] = [t for t in todo if t not in planned]
        # one solve is one decision: every award it makes took its time
        tick()
        for _ in range(len(planned) - 1):
            fleet.award_ms.append(fleet.award_ms[-1])
            fleet.award_cpu_ms.append(fleet.award_cpu_ms[-1])

    def solve(self, fleet: Fleet, todo: list[str]) -> dict[str, list[str]]:
        from pyvrp import Model
        from pyvrp.stop import MaxRuntime

        m = Model()
        end_loc = m.add_location(*fleet.depot)
        end = m.add_depot(end_loc)
        robots = list(fleet.plans)
        for rid in robots:
            p = fleet.plans[rid]
            loc = m.add_location(*p.point)
            start = m.add_depot(loc)
            early = math.ceil(p.start(fleet.now) * SCALE)
            m.add_vehicle_type(1, start_depot=start, end_depot=end, tw_early=early, name=rid)
        for tid in todo:
            t = fleet.tasks[tid]
            m.add_client(
                m.add_location(*t.point),
                service_duration=math.ceil(t.service * SCALE),
                tw_late=math.floor(t.deadline * SCALE),
                prize=PRIZE,
                required=False,
                name=tid,
            )
        locs = m.locations
        for a in locs:
            for b in locs:
                d = travel_s((a.x, a.y), (b.x, b.y)) * SCALE
                m.add_edge(a, b, round(d), math.ceil(d - 1e-9))
        res = m.solve(MaxRuntime(self.seconds), seed=self.seed, display=False)
        out: dict[str, list[str]] = {}
        for route in res.best.routes():
            rid = robots[route.vehicle_type()]
            out[rid] = _on_time(fleet, rid, [todo[a.idx] for a in route if a.is_client()])
        return out


def _on_time(fleet: Fleet, rid: str, route: list[str]) -> list[str]:
    """``route`` without the stops it would reach late (a best solution with time warp,
    when the search found no feasible one in time): those stay in the pool."""
    p = fleet.plans[rid]
    t = p.start(fleet.now)
    at = p.point
    keep: list[str] = []
    for tid in route:
        task = fleet.tasks[tid]
        arrive = t + travel_s(at, task.point)
        if arrive > task.deadline + 1e-6:
            continue
        keep.append(tid)
        t = arrive + task.service
        at = task.point
    return keep
