"""Ray casts against the walls, vectorised with numpy (the range fan and camera occlusion).

A ray from ``p`` along unit ``d`` meets the wall ``a + u e`` (``0 <= u <= 1``) where
``p + t d = a + u e``; with ``cross(v, w) = v_x w_y - v_y w_x`` and ``q = a - p`` that is
``t = cross(q, e) / cross(d, e)`` and ``u = cross(q, d) / cross(d, e)`` (parallel walls,
``cross(d, e) = 0``, are never hit). All beams against all walls is one array expression,
an order of magnitude cheaper than one physics query per beam. Walls have the physics'
half-thickness ``WALL_RADIUS_M``: a hit is reported where the ray meets the wall's face and
its ends reach that much further, matching where the base's disc touches them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from app.robot.sim.physics import WALL_RADIUS_M
from app.robot.world import Wall

_PREFILTER_ABOVE = 256
"""With more walls than this (maps), first keep those whose bounding box is within reach."""


class WallRays:
    def __init__(self, walls: Iterable[Wall]) -> None:
        arr = np.array([w.as_list() for w in walls], dtype=float).reshape(-1, 4)
        self._ax, self._ay = arr[:, 0], arr[:, 1]
        self._ex, self._ey = arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1]
        length = np.hypot(self._ex, self._ey)
        self._length = np.maximum(length, 1e-12)
        self._u_pad = np.where(length > 0, WALL_RADIUS_M / np.maximum(length, 1e-12), 0.0)

    def _near(self, x_m: float, y_m: float, reach_m: float) -> NDArray[np.bool_] | None:
        """Walls whose bounding box comes within ``reach_m`` (None = all: few walls)."""
        if self._ax.size <= _PREFILTER_ABOVE:
            return None
        bx0 = np.minimum(self._ax, self._ax + self._ex) - reach_m
        bx1 = np.maximum(self._ax, self._ax + self._ex) + reach_m
        by0 = np.minimum(self._ay, self._ay + self._ey) - reach_m
        by1 = np.maximum(self._ay, self._ay + self._ey) + reach_m
        return np.asarray((bx0 <= x_m) & (x_m <= bx1) & (by0 <= y_m) & (y_m <= by1))

    def _hits(
        self,
        x_m: float,
        y_m: float,
        dx: NDArray[np.float64],
        dy: NDArray[np.float64],
        reach_m: float,
    ) -> NDArray[np.float64]:
        """Distance ``t`` along each ray (rows) to each wall (columns); ``inf`` = no hit."""
        near = self._near(x_m, y_m, reach_m)
        ax, ay, ex1, ey1, length, pad1 = (
            self._ax,
            self._ay,
            self._ex,
            self._ey,
            self._length,
            self._u_pad,
        )
        if near is not None:
            ax, ay, ex1, ey1, length, pad1 = (
                ax[near],
                ay[near],
                ex1[near],
                ey1[near],
                length[near],
                pad1[near],
            )
        qx = (ax - x_m)[None, :]
        qy = (ay - y_m)[None, :]
        ex, ey = ex1[None, :], ey1[None, :]
        dxc, dyc = dx[:, None], dy[:, None]
        den = dxc * ey - dyc * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qx * ey - qy * ex) / den
            u = (qx * dyc - qy * dxc) / den
        pad = pad1[None, :]
        ok = (np.abs(den) > 1e-12) & (u >= -pad) & (u <= 1.0 + pad) & (t >= 0.0)
        # the thick wall's face is r / sin(angle between ray and wall) before its centre line
        sin_a = np.maximum(np.abs(den) / length[None, :], 0.05)
        hits = np.where(ok, np.maximum(t - WALL_RADIUS_M / sin_a, 0.0), np.inf)
        if hits.shape[1] == 0:
            return np.full((hits.shape[0], 1), np.inf)
        return hits

    def cast(
        self,
        x_m: float,
        y_m: float,
        angles_rad: Sequence[float] | NDArray[np.float64],
        max_m: float,
    ) -> NDArray[np.float64]:
        """Range along each absolute angle to the nearest wall, capped at ``max_m``."""
        a = np.asarray(angles_rad, dtype=float)
        if self._ax.size == 0:
            return np.full(a.shape, max_m)
        t = self._hits(x_m, y_m, np.cos(a), np.sin(a), max_m)
        return np.minimum(t.min(axis=1), max_m)

    def occluded(
        self,
        x_m: float,
        y_m: float,
        targets: Sequence[tuple[float, float]],
        margins_m: Sequence[float],
    ) -> list[bool]:
        """Whether a wall crosses the line to each target (ignoring its last ``margins_m``)."""
        if not targets or self._ax.size == 0:
            return [False] * len(targets)
        tx = np.array([p[0] for p in targets]) - x_m
        ty = np.array([p[1] for p in targets]) - y_m
        dist = np.hypot(tx, ty)
        safe = np.maximum(dist, 1e-12)
        t = self._hits(x_m, y_m, tx / safe, ty / safe, float(dist.max())).min(axis=1)
        return [bool(v) for v in t < dist - np.asarray(margins_m, dtype=float)]
