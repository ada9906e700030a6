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


class WallRays:
    def __init__(self, walls: Iterable[Wall]) -> None:
        arr = np.array([w.as_list() for w in walls], dtype=float).reshape(-1, 4)
        self._ax, self._ay = arr[:, 0], arr[:, 1]
        self._ex, self._ey = arr[:, 2] - arr[:, 0], arr[:, 3] - arr[:, 1]
        length = np.hypot(self._ex, self._ey)
        self._length = np.maximum(length, 1e-12)
        self._u_pad = np.where(length > 0, WALL_RADIUS_M / np.maximum(length, 1e-12), 0.0)

    def _hits(
        self, x_m: float, y_m: float, dx: NDArray[np.float64], dy: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Distance ``t`` along each ray (rows) to each wall (columns); ``inf`` = no hit."""
        qx = (self._ax - x_m)[None, :]
        qy = (self._ay - y_m)[None, :]
        ex, ey = self._ex[None, :], self._ey[None, :]
        dxc, dyc = dx[:, None], dy[:, None]
        den = dxc * ey - dyc * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qx * ey - qy * ex) / den
            u = (qx * dyc - qy * dxc) / den
        pad = self._u_pad[None, :]
        ok = (np.abs(den) > 1e-12) & (u >= -pad) & (u <= 1.0 + pad) & (t >= 0.0)
        # the thick wall's face is r / sin(angle between ray and wall) before its centre line
        sin_a = np.maximum(np.abs(den) / self._length[None, :], 0.05)
        return np.where(ok, np.maximum(t - WALL_RADIUS_M / sin_a, 0.0), np.inf)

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
        t = self._hits(x_m, y_m, np.cos(a), np.sin(a))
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
        t = self._hits(x_m, y_m, tx / safe, ty / safe).min(axis=1)
        return [bool(v) for v in t < dist - np.asarray(margins_m, dtype=float)]
