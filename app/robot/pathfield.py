"""A distance field: path lengths from one start to every free cell, and paths out of it.

:meth:`GridMap.distances_from <app.robot.map.GridMap.distances_from>` makes one. Its sweep
may be bounded at first and grows when a farther cell is asked for; ``distances_m[row, col]``
(the complete sweep) is the 16-connected grid distance (``inf`` if unreachable);
:meth:`DistanceField.path_to` walks the sweep's predecessor tree back to the start and
string-pulls it, and :meth:`DistanceField.distance_to` is that path's length: exact in plain
sight (one straight segment), else within a few centimetres of the true shortest path around
the inflated walls. A field is symmetric: rooted at a goal, ``distance_to(robot)`` is the
robot's distance to that goal, which is how a static map serves many goals cheaply.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from app.robot.map import GridMap

Cell = tuple[int, int]
Point = tuple[float, float]
_PATH_CACHE_SIZE = 512


def _path_length(points: list[Point]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


class DistanceField:
    """Path distances from one start to every cell (``inf`` if unreachable).

    The sweep behind it may be bounded (``reach_m``, metres of path): a cell beyond the bound
    but in the start's connected component makes it sweep again, farther (at least twice as
    far, and far enough for that cell's straight-line distance twice over), up to complete.
    """

    def __init__(
        self, grid: GridMap, start_m: Point, start_cell: Cell | None, reach_m: float = math.inf
    ) -> None:
        self.grid = grid
        self.start_m = start_m
        self.start_cell = start_cell
        self.reach_m = reach_m
        self._paths: dict[Cell, list[Point]] = {}
        if start_cell is None:
            self._dist: NDArray[np.float64] = np.full(grid.free.shape, np.inf)
            self._pred: NDArray[np.int32] = np.zeros(0, dtype=np.int32)
            self.reach_m = math.inf
        else:
            if reach_m >= grid.longest_path_m:
                self.reach_m = math.inf
            self._dist, self._pred = grid._sweep(start_cell, self.reach_m)

    @property
    def complete(self) -> bool:
        """Whether every reachable cell has its distance (no bound left)."""
        return not math.isfinite(self.reach_m)

    @property
    def distances_m(self) -> NDArray[np.float64]:
        """Distance of every cell (the complete sweep: computed now if still bounded)."""
        if not self.complete:
            self._sweep_to(math.inf)
        return self._dist

    @property
    def predecessors(self) -> NDArray[np.int32]:
        """scipy's predecessor array over the free-cell nodes (-9999 at the start/unreached)."""
        return self._pred

    def _sweep_to(self, reach_m: float) -> None:
        assert self.start_cell is not None
        if reach_m >= self.grid.longest_path_m:
            reach_m = math.inf
        self._dist, self._pred = self.grid._sweep(self.start_cell, reach_m)
        self.reach_m = reach_m
        self._paths.clear()

    def _distance_at(self, cell: Cell) -> float:
        """The cell's distance, extending a bounded sweep when the cell may lie beyond it."""
        d = float(self._dist[cell])
        if math.isfinite(d) or self.complete or self.start_cell is None:
            return d
        if not self.grid.connected(self.start_cell, cell):
            return math.inf
        straight = math.dist(self.grid.center_of(self.start_cell), self.grid.center_of(cell))
        reach = max(2.0 * self.reach_m, 2.0 * straight + 5.0)
        while True:
            self._sweep_to(reach)
            d = float(self._dist[cell])
            if math.isfinite(d) or self.complete:
                return d
            reach *= 2.0

    def _start_point(self) -> Point:
        """Where free-space planning begins: the start itself, or its snapped free cell."""
        assert self.start_cell is not None
        if self.grid.is_free(*self.start_m):
            return self.start_m
        return self.grid.center_of(self.start_cell)

    def _goal(self, x_m: float, y_m: float) -> tuple[Cell, Point] | None:
        if self.start_cell is None or not self.grid.contains(x_m, y_m):
            return None
        cell = self.grid.nearest_free_cell(x_m, y_m)
        if cell is None or not math.isfinite(self._distance_at(cell)):
            return None
        point = (x_m, y_m) if self.grid.is_free(x_m, y_m) else self.grid.center_of(cell)
        return cell, point

    def grid_distance_to(self, x_m: float, y_m: float) -> float:
        """The raw 16-connected grid distance (cheap, <= ~2.7 % long), ``inf`` if unreachable."""
        goal = self._goal(x_m, y_m)
        if goal is None:
            return math.inf
        return float(self._dist[goal[0]])

    def distance_to(self, x_m: float, y_m: float) -> float:
        """Path length in metres from the start to the point, ``math.inf`` if unreachable."""
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            return math.inf
        path = self.path_to(x_m, y_m)
        if not path:
            return math.inf
        return _path_length(path)

    def path_to(self, x_m: float, y_m: float) -> list[Point]:
        """Waypoints from the start to the point (string-pulled); ``[]`` if unreachable.

        The first point is the start, the last the goal; a snapped start or goal adds the
        snapped free point next to it.
        """
        goal = self._goal(x_m, y_m)
        if goal is None:
            return []
        cell, goal_pt = goal
        core = self._paths.get(cell)
        if core is None:
            core = self._plan(cell, goal_pt)
            if len(self._paths) >= _PATH_CACHE_SIZE:
                self._paths.clear()
            self._paths[cell] = core
        path = list(core)
        if path[-1] != goal_pt:
            path.append(goal_pt)
        if path[0] != self.start_m:
            path.insert(0, self.start_m)
        if path[-1] != (x_m, y_m):
            path.append((x_m, y_m))
        return path

    def _plan(self, goal_cell: Cell, goal_pt: Point) -> list[Point]:
        start_pt = self._start_point()
        if self.grid.segment_free(*start_pt, *goal_pt):
            return [start_pt, goal_pt]
        cells = self._descend(goal_cell)
        points = [start_pt, *(self.grid.center_of(c) for c in cells[1:-1]), goal_pt]
        return self._string_pull(points)

    def _descend(self, goal_cell: Cell) -> list[Cell]:
        """Cells from the start to the goal, following the sweep's predecessors."""
        pred = self.predecessors
        node = self.grid._node_index(goal_cell)
        nodes: list[int] = []
        for _ in range(len(pred)):
            node = pred.item(node)
            if node < 0:
                break
            nodes.append(node)
        nodes.reverse()
        rows_cols = self.grid._node_cells(nodes)
        return [*((int(r), int(c)) for r, c in rows_cols), goal_cell]

    def _string_pull(self, points: list[Point]) -> list[Point]:
        """Keep a waypoint only where the straight line would leave free space.

        From each anchor, gallop (1, 2, 4, ... points ahead) while the segment stays free, then
        bisect between the last free and the first blocked probe: O(log n) checks per corner.
        """
        seg_free = self.grid.segment_free
        out = [points[0]]
        i, n = 0, len(points)
        while i < n - 1:
            ok, step = i + 1, 1
            bad = n
            while True:
                j = i + step
                if j >= n - 1:
                    if seg_free(*points[i], *points[n - 1]):
                        ok, bad = n - 1, n
                    else:
                        bad = n - 1
                    break
                if seg_free(*points[i], *points[j]):
                    ok, step = j, step * 2
                else:
                    bad = j
                    break
            while bad - ok > 1:
                mid = (ok + bad) // 2
                if seg_free(*points[i], *points[mid]):
                    ok = mid
                else:
                    bad = mid
            out.append(points[ok])
            i = ok
        return self._drop_redundant(out)

    def _drop_redundant(self, points: list[Point]) -> list[Point]:
        """Drop any waypoint whose neighbours see each other, until none can go."""
        changed = True
        while changed and len(points) > 2:
            changed = False
            k = 1
            while k < len(points) - 1:
                if self.grid.segment_free(*points[k - 1], *points[k + 1]):
                    del points[k]
                    changed = True
                else:
                    k += 1
        return points
