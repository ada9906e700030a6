"""Distances from the robot to many goals at once, equal to asking one goal at a time.

:meth:`DistanceOracle.distance <app.behaviors.navigation.DistanceOracle.distance>` answers
for one goal: the straight line when the segment is free on the grid, otherwise the grid
path length (never less than the line), ``inf`` where the map does not connect them.
:func:`goal_distances` gives the same numbers for a column of goals (the thousands of
gotos a service robot may hold), with the work shared:

* the grid distances depend only on the robot's cell (and the grid: a new map starts
  afresh), so they are looked up once per cell the robot enters (the robot's snapped cell
  found once, then one array read per goal's field), kept in the caller's ``memo``;
* the segment test only matters where the grid distance exceeds the straight line, and
  :func:`segments_free` tests all those segments in one ragged numpy pass over every fifth
  of the points :meth:`GridMap.segment_free <app.robot.map.GridMap.segment_free>` samples
  (they are half a cell apart): a skipped point lies within a cell of a tested one, so a
  tested point whose 5x5 neighbourhood of cells is free vouches for its neighbours, a tested
  point off the free cells condemns the segment, and only the segments in between are
  sampled in full.
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from app.robot.driver import Pose

if TYPE_CHECKING:
    from app.robot.map import GridMap

from app.behaviors.navigation import DistanceOracle

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]


def goal_distances(
    oracle: DistanceOracle, pose: Pose, xs: FloatArray, ys: FloatArray, memo: dict[str, Any]
) -> FloatArray:
    """``oracle.distance(pose, xs[i], ys[i])`` for every ``i``; ``memo`` keeps the grid
    distances between calls (the caller passes the same dict for the same goals)."""
    straight = straight_distances(pose, xs, ys, memo)
    grid = oracle.grid
    if grid is None:
        return straight
    cell = (grid._clamped_cell(pose.x_m, pose.y_m), grid.contains(pose.x_m, pose.y_m))
    if memo.get("cell") != cell or memo.get("on") is not grid:
        memo["cell"], memo["on"] = cell, grid
        memo["grid"] = _grid_distances(oracle, grid, pose, cell, xs, ys)
    d: FloatArray = memo["grid"]
    here = (pose.x_m, pose.y_m)
    last = memo.get("out")
    if last is not None and last[0] == here and last[1] is d:
        return last[2]  # the robot has not moved (e-stopped, waiting): the same numbers
    out = np.where(np.isfinite(d), np.maximum(straight, d), np.inf)
    check = np.flatnonzero(np.isfinite(d) & (d > straight))
    if len(check):
        assert grid is not None
        visible = segments_free(grid, pose.x_m, pose.y_m, xs[check], ys[check])
        out[check[visible]] = straight[check[visible]]
    memo["out"] = (here, d, out)
    return out


#: Per oracle: the robot cell (and grid) of the latest lookups and each goal's grid distance
#: from there, shared by every group of gotos and kept while their membership changes.
_AT_CELL: weakref.WeakKeyDictionary[DistanceOracle, dict[str, Any]] = weakref.WeakKeyDictionary()


def _grid_distances(
    oracle: DistanceOracle, grid: GridMap, pose: Pose, cell: Any, xs: FloatArray, ys: FloatArray
) -> FloatArray:
    """``oracle.field_to(goal).grid_distance_to(pose)`` for every goal, with the robot's part
    (its snapped free cell) done once per cell: a field's distance there, extended if bounded."""
    known = _AT_CELL.setdefault(oracle, {})
    if known.get("cell") != cell or known.get("on") is not grid:
        known.clear()
        known["cell"], known["on"], known["d"] = cell, grid, {}
    got: dict[tuple[float, float], float] = known["d"]
    at = grid.nearest_free_cell(pose.x_m, pose.y_m) if cell[1] else None
    out = []
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        d = got.get((x, y))
        if d is None:
            f = oracle.field_to(x, y)
            ok = at is not None and f is not None and f.start_cell is not None
            d = got[(x, y)] = f._distance_at(at) if ok else math.inf  # type: ignore[union-attr,arg-type]
        out.append(d)
    return np.array(out, dtype=np.float64)


def straight_distances(
    pose: Pose, xs: FloatArray, ys: FloatArray, memo: dict[str, Any]
) -> FloatArray:
    """``math.hypot`` from the robot to every goal (as :meth:`Snapshot.straight_to`, to the
    bit), kept in ``memo`` while the robot stays where it is."""
    here = (pose.x_m, pose.y_m)
    known = memo.get("straight")
    if known is not None and known[0] == here:
        return known[1]
    x, y = here
    out = np.array(
        [math.hypot(a - x, b - y) for a, b in zip(xs.tolist(), ys.tolist(), strict=True)]
    )
    memo["straight"] = (here, out)
    return out


#: The latest grid's cells whose 5x5 neighbourhood is free (the map is static).
_CLEAR: dict[str, Any] = {}


def segments_free(
    grid: GridMap,
    x0_m: float,
    y0_m: float,
    xs: FloatArray,
    ys: FloatArray,
) -> BoolArray:
    """``grid.segment_free(x0_m, y0_m, xs[i], ys[i])`` for every ``i`` (see the module doc)."""
    m = len(xs)
    if m == 0:
        return np.zeros(0, dtype=bool)
    if _CLEAR.get("of") is not grid:
        clear = ndimage.binary_erosion(grid.free, np.ones((5, 5), dtype=bool), border_value=0)
        _CLEAR["of"], _CLEAR["cells"] = grid, clear.ravel()
    res = grid.resolution_m
    dx, dy = xs - x0_m, ys - y0_m
    length = np.array([math.hypot(a, b) for a, b in zip(dx.tolist(), dy.tolist(), strict=True)])
    n = np.maximum(2, np.ceil(length / (0.5 * res)).astype(np.int64) + 1)
    r0, c0 = _cells(grid, x0_m, y0_m, dx, dy, np.zeros(m), n)
    r1, c1 = _cells(grid, x0_m, y0_m, dx, dy, n - 1, n)
    rows, cols = grid.shape
    inside = (np.minimum(c0, c1) >= 0) & (np.minimum(r0, r1) >= 0)
    inside &= (np.maximum(c0, c1) < cols) & (np.maximum(r0, r1) < rows)
    out = np.zeros(m, dtype=bool)
    todo = np.flatnonzero(inside)
    if len(todo) == 0:
        return out
    free = grid.free.ravel()
    # every fifth sample and the last (each skipped one is within two steps of one)
    ks = (n[todo] + 3) // 5 + 1
    flat, first = _samples(grid, x0_m, y0_m, dx[todo], dy[todo], n[todo], ks, cols)
    hit = np.logical_and.reduceat(free[flat], first)
    sure = np.logical_and.reduceat(_CLEAR["cells"][flat], first)
    out[todo] = sure
    unsure = todo[hit & ~sure]
    if len(unsure):
        nu = n[unsure]
        full, first = _samples(grid, x0_m, y0_m, dx[unsure], dy[unsure], nu, nu, cols)
        out[unsure] = np.logical_and.reduceat(free[full], first)
    return out


def _samples(
    grid: GridMap,
    x0_m: float,
    y0_m: float,
    dx: FloatArray,
    dy: FloatArray,
    n: npt.NDArray[np.int64],
    k: npt.NDArray[np.int64],
    cols: int,
) -> tuple[IntArray, IntArray]:
    """Flat cell indices of ``k[i]`` of segment ``i``'s ``n[i]`` sample points (all when
    ``k is n``, else every fifth and the last), and where each segment's run starts."""
    first = np.concatenate([[0], np.cumsum(k)[:-1]])
    j = np.arange(int(k.sum())) - np.repeat(first, k)
    idx = np.minimum(j * (1 if k is n else 5), np.repeat(n - 1, k))
    r, c = _cells(grid, x0_m, y0_m, np.repeat(dx, k), np.repeat(dy, k), idx, np.repeat(n, k))
    return (r * cols + c).astype(np.intp), first


def _cells(
    grid: GridMap,
    x0_m: float,
    y0_m: float,
    dx: FloatArray,
    dy: FloatArray,
    idx: npt.ArrayLike,
    n: npt.NDArray[np.int64],
) -> tuple[FloatArray, FloatArray]:
    """(row, col) of sample ``idx`` of ``n`` along each segment, computed exactly as
    ``segment_free`` does (``t = idx * (1 / (n - 1))``)."""
    res = grid.resolution_m
    ox, oy = grid.origin_m
    t = np.asarray(idx, dtype=np.float64) * (1.0 / (n - 1))
    return np.floor((y0_m + t * dy - oy) / res), np.floor((x0_m + t * dx - ox) / res)
