"""Distances from the robot to many goals at once, equal to asking one goal at a time.

:meth:`DistanceOracle.distance <app.behaviors.navigation.DistanceOracle.distance>` answers
for one goal: the straight line when the segment is free on the grid, otherwise the grid
path length (never less than the line), ``inf`` where the map does not connect them.
:func:`goal_distances` gives the same numbers for a column of goals (the thousands of
gotos a service robot may hold), with the work shared:

* the grid distances depend only on the robot's cell (and the grid: a new map starts
  afresh), so they are looked up once per cell the robot enters (one lookup per goal,
  kept in the caller's ``memo``);
* the segment test only matters where the grid distance exceeds the straight line, and
  :func:`segments_free` samples all those segments in one ragged numpy pass, at exactly
  the points :meth:`GridMap.segment_free <app.robot.map.GridMap.segment_free>` uses.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.robot.driver import Pose

if TYPE_CHECKING:
    from app.behaviors.navigation import DistanceOracle
    from app.robot.map import GridMap

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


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
        memo["grid"] = np.array(
            [
                oracle.field_to(x, y).grid_distance_to(pose.x_m, pose.y_m)  # type: ignore[union-attr]
                for x, y in zip(xs.tolist(), ys.tolist(), strict=True)
            ],
            dtype=np.float64,
        )
    d: FloatArray = memo["grid"]
    out = np.where(np.isfinite(d), np.maximum(straight, d), np.inf)
    check = np.flatnonzero(np.isfinite(d) & (d > straight))
    if len(check):
        assert oracle.grid is not None
        visible = segments_free(oracle.grid, pose.x_m, pose.y_m, xs[check], ys[check])
        out[check[visible]] = straight[check[visible]]
    return out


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


def segments_free(
    grid: GridMap, x0_m: float, y0_m: float, xs: FloatArray, ys: FloatArray
) -> BoolArray:
    """``grid.segment_free(x0_m, y0_m, xs[i], ys[i])`` for every ``i``, in one pass."""
    m = len(xs)
    if m == 0:
        return np.zeros(0, dtype=bool)
    res = grid.resolution_m
    ox, oy = grid.origin_m
    dx, dy = xs - x0_m, ys - y0_m
    length = np.array([math.hypot(a, b) for a, b in zip(dx.tolist(), dy.tolist(), strict=True)])
    n = np.maximum(2, np.ceil(length / (0.5 * res)).astype(np.int64) + 1)
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    k = np.arange(int(n.sum())) - np.repeat(first, n)
    t = k * np.repeat(1.0 / (n - 1), n)
    cs = np.floor((x0_m + t * np.repeat(dx, n) - ox) / res)
    rs = np.floor((y0_m + t * np.repeat(dy, n) - oy) / res)
    rows, cols = grid.shape
    last = first + n - 1
    c_lo, c_hi = np.minimum(cs[first], cs[last]), np.maximum(cs[first], cs[last])
    r_lo, r_hi = np.minimum(rs[first], rs[last]), np.maximum(rs[first], rs[last])
    inside = (c_lo >= 0) & (r_lo >= 0) & (c_hi < cols) & (r_hi < rows)
    ok = grid.free[
        np.clip(rs, 0, rows - 1).astype(np.intp), np.clip(cs, 0, cols - 1).astype(np.intp)
    ]
    return inside & np.logical_and.reduceat(ok, first)
