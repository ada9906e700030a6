"""The occupancy grid and true path distance from the robot to any goal (paper phase 3).

A :class:`GridMap` is a 2-D boolean raster of the world at ``resolution_m`` per cell: cells a
robot *centre* may occupy are *free*; walls are grown ("inflated") by the robot radius so that a
point-sized planner keeps the round base off them. Row ``r``, column ``c`` is the cell whose
lower-left corner is ``origin + (c, r) * resolution`` (x to the right, y up).

:meth:`GridMap.distances_from` runs a Dijkstra sweep from a cell over a 16-connected graph of
free cells (the eight neighbours plus the eight knight moves, so the grid metric is within
~2.7 % of Euclidean; ``neighbourhood=32`` halves that for twice the cost) and returns a
:class:`DistanceField`. The sweep first covers ``FIRST_REACH_M`` of path around its start (a
few milliseconds even on a large map) and grows on demand; cells in another connected
component are unreachable at once. One field answers the path length to every cell, which is
why the behaviors can refresh all their time-to-goal estimates each cycle.
:meth:`DistanceField.distance_to` is exact (Euclidean) when the goal is in plain sight, else it
"string-pulls" the grid path (drops waypoints while the straight segment stays free) and
returns that length, never more than the grid metric. Points inside the inflated obstacles
snap to the nearest free cell.

ROS ``map_server`` maps (PGM + YAML) load with :meth:`GridMap.from_ros` (see ``rosmap.py``).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

if TYPE_CHECKING:
    from app.robot.world import World

from app.robot.moves import moves as _moves
from app.robot.sweeper import WORKER_MIN_NODES, SweepWorker

BoolGrid = NDArray[np.bool_]
FloatGrid = NDArray[np.float64]
Cell = tuple[int, int]

_FIELD_CACHE_SIZE = 4
#: A new distance field first searches this far (metres of path); farther cells extend it.
FIRST_REACH_M = 40.0


def _segment_distances(px: FloatGrid, py: FloatGrid, wall: tuple[float, ...]) -> FloatGrid:
    """Distance from every point (px, py) to the segment ``wall`` = (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = wall
    dx, dy = x1 - x0, y1 - y0
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return np.asarray(np.hypot(px - x0, py - y0))
    u = np.clip(((px - x0) * dx + (py - y0) * dy) / length2, 0.0, 1.0)
    return np.asarray(np.hypot(px - (x0 + u * dx), py - (y0 + u * dy)))


class GridMap:
    """An occupancy grid: ``occupied`` (obstacles as mapped) and ``free`` (inflated, plannable)."""

    def __init__(
        self,
        occupied: BoolGrid,
        resolution_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        inflate_m: float = 0.35,
        free: BoolGrid | None = None,
        unknown: BoolGrid | None = None,
        neighbourhood: int = 16,
    ) -> None:
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise ValueError(f"resolution_m must be a positive number, got {resolution_m!r}")
        if not (math.isfinite(inflate_m) and inflate_m >= 0):
            raise ValueError(f"inflate_m must be a non-negative number, got {inflate_m!r}")
        occ = np.asarray(occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise ValueError(f"occupied must be a non-empty 2-D grid, got shape {occ.shape}")
        self.occupied: BoolGrid = occ
        self._moves = _moves(neighbourhood)
        self.neighbourhood = neighbourhood
        """Moves per cell of the planning graph: 8, 16 (default) or 32 (more exact, ~2x cost)."""
        self.unknown: BoolGrid = (
            np.zeros_like(occ) if unknown is None else np.asarray(unknown, dtype=bool)
        )
        self.resolution_m = float(resolution_m)
        self.origin_m = (float(origin_m[0]), float(origin_m[1]))
        self.inflate_m = float(inflate_m)
        self.map_origin_m: tuple[float, float] = self.origin_m
        """Where the grid's lower-left corner is in the source map's own frame (ROS maps)."""
        if free is None:
            blocked = occ | self.unknown
            if blocked.any():
                clear_cells = ndimage.distance_transform_edt(~blocked)
                clearance = np.asarray(clear_cells, dtype=float) * self.resolution_m
                # distance from a cell centre to the nearest obstacle cell's edge
                free = (~blocked) & (clearance - 0.5 * self.resolution_m > self.inflate_m)
            else:
                free = np.ones_like(occ)
        self.free: BoolGrid = np.asarray(free, dtype=bool)
        self._graph: Any = None
        self._index: NDArray[np.int64] | None = None
        self._cells: NDArray[np.int64] | None = None
        self._nearest: NDArray[np.int64] | None = None
        self._labels: NDArray[np.int32] | None = None
        self._worker: SweepWorker | None = None
        self.worker_nodes = WORKER_MIN_NODES
        """Grids with this many free cells sweep in a child process (``sweeper.py``)."""
        self._fields: OrderedDict[Cell, tuple[FloatGrid, NDArray[np.int32]]] = OrderedDict()

    # ----- construction -------------------------------------------------------------------

    @classmethod
    def from_world(
        cls,
        world: World,
        resolution_m: float = 0.1,
        inflate_m: float = 0.35,
        neighbourhood: int = 16,
    ) -> GridMap:
        """Rasterise the world's walls (boundary included), inflated by ``inflate_m``; a world
        made from a map file plans on the map's cells (``OccupancyMap.planning_grid``)."""
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise ValueError(f"resolution_m must be a positive number, got {resolution_m!r}")
        if world.occupancy is not None:  # a map file's world: plan on its own cells
            return world.occupancy.planning_grid(inflate_m, neighbourhood=neighbourhood)
        cols = max(1, math.ceil(world.width_m / resolution_m - 1e-9))
        rows = max(1, math.ceil(world.height_m / resolution_m - 1e-9))
        xs = (np.arange(cols) + 0.5) * resolution_m
        ys = (np.arange(rows) + 0.5) * resolution_m
        px, py = np.meshgrid(xs, ys)
        nearest = np.full(px.shape, np.inf)
        for wall in world.all_walls():
            np.minimum(nearest, _segment_distances(px, py, tuple(wall.as_list())), out=nearest)
        occupied = nearest <= resolution_m * math.sqrt(0.5)
        free = nearest > inflate_m
        return cls(
            occupied, resolution_m, (0.0, 0.0), inflate_m, free=free, neighbourhood=neighbourhood
        )

    @classmethod
    def from_ros(
        cls,
        yaml_path: str | Path,
        inflate_m: float = 0.35,
        keep_origin: bool = False,
        resolution_m: float | None = None,
        neighbourhood: int = 16,
    ) -> GridMap:
        """Load a ROS ``map_server`` map (YAML + image). See :mod:`app.robot.rosmap`.

        By default the grid's lower-left corner is placed at (0, 0) so it lines up with a
        :class:`World` (``World.from_grid``); the YAML ``origin`` is kept in ``map_origin_m``.
        ``resolution_m`` (coarser than the file's) merges blocks of pixels for planning.
        """
        from app.robot.rosmap import load_ros_map

        return load_ros_map(
            yaml_path,
            inflate_m=inflate_m,
            keep_origin=keep_origin,
            resolution_m=resolution_m,
            neighbourhood=neighbourhood,
        )

    # ----- geometry -----------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        rows, cols = self.shape
        return (cols * self.resolution_m, rows * self.resolution_m)

    def cell_of(self, x_m: float, y_m: float) -> Cell:
        """The (row, col) containing a point; may lie outside the grid."""
        c = math.floor((x_m - self.origin_m[0]) / self.resolution_m)
        r = math.floor((y_m - self.origin_m[1]) / self.resolution_m)
        return (r, c)

    def center_of(self, cell: Cell) -> tuple[float, float]:
        r, c = cell
        return (
            self.origin_m[0] + (c + 0.5) * self.resolution_m,
            self.origin_m[1] + (r + 0.5) * self.resolution_m,
        )

    def _in_grid(self, cell: Cell) -> bool:
        rows, cols = self.shape
        return 0 <= cell[0] < rows and 0 <= cell[1] < cols

    def contains(self, x_m: float, y_m: float) -> bool:
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            return False
        w, h = self.size_m
        return (
            self.origin_m[0] <= x_m <= self.origin_m[0] + w
            and self.origin_m[1] <= y_m <= self.origin_m[1] + h
        )

    def _clamped_cell(self, x_m: float, y_m: float) -> Cell:
        rows, cols = self.shape
        r, c = self.cell_of(x_m, y_m)
        return (min(max(r, 0), rows - 1), min(max(c, 0), cols - 1))

    def is_free(self, x_m: float, y_m: float) -> bool:
        """Whether the robot's centre may be at this point (inside the grid, off the inflation)."""
        if not self.contains(x_m, y_m):
            return False
        return bool(self.free[self._clamped_cell(x_m, y_m)])

    def is_occupied(self, x_m: float, y_m: float) -> bool:
        """Whether the point is on a mapped obstacle (not inflated); outside counts as occupied."""
        if not self.contains(x_m, y_m):
            return True
        return bool(self.occupied[self._clamped_cell(x_m, y_m)])

    def nearest_free_cell(self, x_m: float, y_m: float) -> Cell | None:
        """The free cell nearest to a point (the point's own cell when free); None if none."""
        cell = self._clamped_cell(x_m, y_m)
        if self.free[cell]:
            return cell
        if not self.free.any():
            return None
        if self._nearest is None:
            _, idx = ndimage.distance_transform_edt(~self.free, return_indices=True)
            self._nearest = np.asarray(idx, dtype=np.int64)
        return (int(self._nearest[0][cell]), int(self._nearest[1][cell]))

    def warm(self) -> None:
        """Build now what the first queries would build (the planning graph, or the sweep
        process of a big grid; the nearest-free index, the components): work
        that belongs at start-up, not inside the first control cycle or request."""
        if not self._sweeps_elsewhere() and self._graph is None:
            self._build_graph()
        if self._index is None:
            self._build_nodes()
        if self.free.any():
            self.nearest_free_cell(0.0, 0.0)
            self.connected((0, 0), (0, 0))
        if self._worker is not None:
            self._worker.wait_ready()

    def segment_free(self, x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> bool:
        """Whether every point of the straight segment is on free cells."""
        length = math.hypot(x1_m - x0_m, y1_m - y0_m)
        n = max(2, math.ceil(length / (0.5 * self.resolution_m)) + 1)
        t = np.arange(n) * (1.0 / (n - 1))
        cs = np.floor((x0_m + t * (x1_m - x0_m) - self.origin_m[0]) / self.resolution_m)
        rs = np.floor((y0_m + t * (y1_m - y0_m) - self.origin_m[1]) / self.resolution_m)
        # The samples are monotone along the segment (IEEE rounding is monotone), so the
        # extreme cells are the end samples: no reductions needed for the bounds check.
        rows, cols = self.shape
        if min(cs[0], cs[-1]) < 0 or min(rs[0], rs[-1]) < 0:
            return False
        if max(cs[0], cs[-1]) >= cols or max(rs[0], rs[-1]) >= rows:
            return False
        return bool(self.free[rs.astype(np.intp), cs.astype(np.intp)].all())

    # ----- planning -----------------------------------------------------------------------

    def _build_nodes(self) -> None:
        """The node number of every free cell (``_index``) and the cell of every node."""
        index = np.full(self.free.shape, -1, dtype=np.int64)
        cells = np.argwhere(self.free)
        index[self.free] = np.arange(len(cells))
        self._index, self._cells = index, cells

    def _sweeps_elsewhere(self) -> bool:
        """Whether sweeps run in a :class:`SweepWorker` (big grids; started on first use)."""
        if self._worker is None and self.worker_nodes <= int(np.count_nonzero(self.free)):
            self._worker = SweepWorker(self.free, self.resolution_m, self.neighbourhood)
        return self._worker is not None

    def _build_graph(self) -> None:
        self._build_nodes()
        free = self.free
        rows, cols = self.shape
        index, cells = self._index, self._cells
        assert index is not None and cells is not None
        pad = max(max(abs(dr), abs(dc)) for dr, dc, _ in self._moves)
        padded = np.zeros((rows + 2 * pad, cols + 2 * pad), dtype=bool)
        padded[pad:-pad, pad:-pad] = free
        src_r, src_c = cells[:, 0], cells[:, 1]
        heads, tails, weights = [], [], []
        for dr, dc, crossed in self._moves:
            ok = padded[src_r + dr + pad, src_c + dc + pad].copy()
            for mr, mc in crossed:
                ok &= padded[src_r + mr + pad, src_c + mc + pad]
            heads.append(index[src_r[ok], src_c[ok]])
            tails.append(index[src_r[ok] + dr, src_c[ok] + dc])
            weights.append(np.full(int(ok.sum()), math.hypot(dr, dc) * self.resolution_m))
        n = len(cells)
        self._graph = csr_matrix(
            (np.concatenate(weights), (np.concatenate(heads), np.concatenate(tails))),
            shape=(n, n),
        )

    def _sweep(self, start: Cell, limit_m: float = math.inf) -> tuple[FloatGrid, NDArray[np.int32]]:
        """Dijkstra from ``start``; with a finite ``limit_m`` only the cells that near (the
        rest ``inf``). Complete sweeps are kept (the last few start cells)."""
        complete = not math.isfinite(limit_m)
        cached = self._fields.get(start) if complete else None
        if cached is not None:
            self._fields.move_to_end(start)
            return cached
        if self._index is None:
            self._build_nodes()
        assert self._index is not None and self._cells is not None
        node = int(self._index[start])
        if self._sweeps_elsewhere():
            assert self._worker is not None
            dist_flat, pred = self._worker.sweep(node, limit_m)
        else:
            if self._graph is None:
                self._build_graph()
            dist_flat, pred = dijkstra(
                self._graph, directed=True, indices=node, return_predecessors=True, limit=limit_m
            )
        dist = np.full(self.free.shape, np.inf)
        dist[self._cells[:, 0], self._cells[:, 1]] = dist_flat
        dist.setflags(write=False)
        result = (dist, np.asarray(pred, dtype=np.int32))
        if complete:
            self._fields[start] = result
            if len(self._fields) > _FIELD_CACHE_SIZE:
                self._fields.popitem(last=False)
        return result

    def connected(self, a: Cell, b: Cell) -> bool:
        """Whether a path joins two free cells (the same 4-connected component: every move
        of the planning graph needs the cells it crosses free, so no move joins more)."""
        if self._labels is None:
            labels, _ = ndimage.label(self.free)
            self._labels = np.asarray(labels, dtype=np.int32)
        la = int(self._labels[a])
        return la != 0 and la == int(self._labels[b])

    @property
    def longest_path_m(self) -> float:
        """No shortest path is longer than this (every free cell once, longest move each)."""
        step = max(math.hypot(dr, dc) for dr, dc, _ in self._moves)
        return float(self.free.sum()) * step * self.resolution_m

    def _node_index(self, cell: Cell) -> int:
        assert self._index is not None
        return int(self._index[cell])

    def _node_cells(self, nodes: list[int]) -> list[list[int]]:
        """[row, col] of graph nodes (one array lookup for a whole path)."""
        assert self._cells is not None
        return self._cells[np.asarray(nodes, dtype=np.int64)].tolist() if nodes else []

    def distances_from(
        self, x_m: float, y_m: float, reach_m: float = FIRST_REACH_M
    ) -> DistanceField:
        """Shortest paths from a point (snapped to the nearest free cell): first to the cells
        within ``reach_m`` of path, extended on demand when a farther cell is asked for."""
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise ValueError(f"start must be finite coordinates, got ({x_m!r}, {y_m!r})")
        start = self.nearest_free_cell(x_m, y_m)
        return DistanceField(self, (x_m, y_m), start, reach_m)


# Re-exported: the field is part of the map's interface.
from app.robot.pathfield import DistanceField  # noqa: E402

__all__ = ["DistanceField", "GridMap"]
