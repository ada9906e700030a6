"""OR-Tools routing as a TSPTW policy: plan a route over the pending tasks, follow it.

The plan is a single-vehicle routing model whose start is the robot's current position
(a virtual node: its travel times are the robot's times to every task) and whose end is a
dummy node reachable from anywhere at no cost (the robot need not return). A time
dimension with no waiting holds each task to ``[now, deadline]`` (hard windows); every
task is optional at a large penalty, so the solver drops what it cannot fit and otherwise
minimises travel. With ``soft=True`` the windows are soft instead
(``SetCumulVarSoftUpperBound``, ``LATE_COST`` per time unit late) and the runner drops what
turns out late, which suits the large instances better. Guided local search runs for
``time_limit_s`` per plan, warm-started from the previous plan when there is one.

The policy re-plans whenever new requests arrive (online reading) and when the plan's next
task is gone; between plans each decision just reads the next task of the plan. Times are
scaled to integers (``SCALE`` per time unit) for the solver.
"""

from __future__ import annotations

import numpy as np

from app.bench.sim import Decision, View

#: Solver ticks per time unit (the matrices are integers; mid-segment positions need not be).
SCALE = 1000
#: Penalty for leaving a task out of the plan, in solver ticks (far above any route cost).
DROP_PENALTY = 10**10
#: Soft mode: cost of one time unit of lateness, relative to one unit of travel.
LATE_COST = 1000


class OrToolsPolicy:
    name = "ortools"
    drops_itself = False

    def __init__(
        self,
        time_limit_s: float = 1.0,
        *,
        soft: bool = False,
        first_solution: str = "PATH_CHEAPEST_ARC",
    ) -> None:
        if not time_limit_s > 0:
            raise ValueError(f"time_limit_s is {time_limit_s!r}; it must be positive")
        self.time_limit_s = time_limit_s
        self.soft = soft
        self.first_solution = first_solution
        if soft:
            self.name = "ortools-soft"
        self.plan: list[int] = []
        self.plans = 0
        self.plan_ms: list[float] = []

    def decide(self, view: View) -> Decision:
        pending = set(view.pending.tolist())
        self.plan = [n for n in self.plan if n in pending]
        if view.new_requests or not self.plan:
            self.plan = self._solve(view)
            self.plans += 1
        return Decision(self.plan[0] if self.plan else None)

    def _solve(self, view: View) -> list[int]:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2

        tasks = view.pending.tolist()
        k = len(tasks)
        start, end = 0, k + 1
        size = k + 2
        cost = np.zeros((size, size), dtype=np.int64)
        idx = np.array(tasks, dtype=np.int64)
        cost[start, 1 : k + 1] = np.ceil(view.times[idx] * SCALE - 1e-6).astype(np.int64)
        cost[1 : k + 1, 1 : k + 1] = np.round(view.matrix[np.ix_(idx, idx)] * SCALE).astype(
            np.int64
        )
        cost[:, start] = 0  # never used: nothing returns to the start
        cost[:, end] = 0
        table = cost.tolist()

        manager = pywrapcp.RoutingIndexManager(size, 1, [start], [end])
        routing = pywrapcp.RoutingModel(manager)

        def transit(i: int, j: int) -> int:
            return int(table[manager.IndexToNode(i)][manager.IndexToNode(j)])

        cb = routing.RegisterTransitCallback(transit)
        routing.SetArcCostEvaluatorOfAllVehicles(cb)
        now_t = int(np.floor(view.now * SCALE))
        horizon = int(np.ceil(float(view.deadline[idx].max()) * SCALE)) + 1
        if self.soft:
            horizon += int(cost.max(initial=0)) * (k + 1)
        routing.AddDimension(cb, 0, max(horizon, now_t + 1), False, "time")
        dim = routing.GetDimensionOrDie("time")
        dim.CumulVar(routing.Start(0)).SetRange(now_t, now_t)
        for i, node in enumerate(tasks, start=1):
            ri = manager.NodeToIndex(i)
            latest = int(np.floor(float(view.deadline[node]) * SCALE + 1e-6))
            if self.soft:
                dim.SetCumulVarSoftUpperBound(ri, max(latest, now_t), LATE_COST)
            else:
                dim.CumulVar(ri).SetRange(now_t, max(latest, now_t))
            routing.AddDisjunction([ri], DROP_PENALTY)

        params = pywrapcp.DefaultRoutingSearchParameters()
        params.first_solution_strategy = getattr(
            routing_enums_pb2.FirstSolutionStrategy, self.first_solution
        )
        params.local_search_metaheuristic = (
            routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
        )
        params.time_limit.FromMilliseconds(max(1, int(self.time_limit_s * 1000)))
        solution = None
        if self.plan:
            where = {node: i for i, node in enumerate(tasks, start=1)}
            routing.CloseModelWithParameters(params)
            initial = routing.ReadAssignmentFromRoutes([[where[n] for n in self.plan]], True)
            if initial is not None:
                solution = routing.SolveFromAssignmentWithParameters(initial, params)
        if solution is None:
            solution = routing.SolveWithParameters(params)
        if solution is None:
            return []
        route: list[int] = []
        index = routing.Start(0)
        index = solution.Value(routing.NextVar(index))
        while not routing.IsEnd(index):
            route.append(tasks[manager.IndexToNode(index) - 1])
            index = solution.Value(routing.NextVar(index))
        return route
