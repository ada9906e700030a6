"""An occupancy map as ROS has it: one value per cell, -1 unknown, 0 free, 100 occupied.

An :class:`OccupancyMap` is what a ``map_server`` file (``rosmap.read_map``) or a
``nav_msgs/OccupancyGrid`` holds: ``values[row, col]`` with row 0 at the *bottom* (y up), the
cell ``(col, row)`` covering ``origin + (col, row) * resolution`` in the map's own frame.
Cells read the way Nav2's static costmap layer reads them: ``>= 100`` occupied, ``< 0``
unknown, anything else free (a ``scale`` map's in-between values are traversable).

It answers what the service needs from a map: whether a point is in an occupied or unknown
cell (and which cell, :meth:`cell_problem`), the clearance to the nearest blocked cell (one
distance transform, computed on first use), the planning grid (:meth:`planning_grid`: the
blocked cells inflated at full resolution, then merged into blocks when the map is large so
that path searches stay fast) and a PNG of itself for the dashboard (:meth:`png`).
"""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

if TYPE_CHECKING:
    from app.robot.map import GridMap

#: Planning grids larger than this many cells are merged into blocks (see ``planning_grid``).
PLAN_MAX_CELLS = 1_000_000
#: Grey levels of the dashboard image, as map_saver writes them.
FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY = 254, 0, 205


class MapFormatError(ValueError):
    """A map file is malformed; the message names the file and the field."""


def block_any(cells: NDArray[np.bool_], factor: int) -> NDArray[np.bool_]:
    """Merge ``factor`` x ``factor`` blocks (padding the top/right edge with False)."""
    rows, cols = cells.shape
    r2, c2 = -(-rows // factor) * factor, -(-cols // factor) * factor
    padded = np.zeros((r2, c2), dtype=bool)
    padded[:rows, :cols] = cells
    return np.asarray(padded.reshape(r2 // factor, factor, c2 // factor, factor).any(axis=(1, 3)))


class OccupancyMap:
    """Occupancy values in the map's frame (see the module docstring)."""

    def __init__(
        self,
        values: NDArray[Any],
        resolution_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        *,
        source: str = "",
    ) -> None:
        vals = np.asarray(values, dtype=np.int8)
        if vals.ndim != 2 or vals.size == 0:
            raise MapFormatError(f"image: the map must be a non-empty 2-D grid, got {vals.shape}")
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise MapFormatError(f"resolution: must be a positive number, got {resolution_m!r}")
        self.values = vals
        self.resolution_m = float(resolution_m)
        self.origin_m = (float(origin_m[0]), float(origin_m[1]))
        self.map_origin_m = self.origin_m
        """Where the file put the lower-left corner (differs from ``origin_m`` once moved)."""
        self.source = source
        self.occupied: NDArray[np.bool_] = vals >= 100
        self.unknown: NDArray[np.bool_] = vals < 0
        self._clearance: NDArray[np.float32] | None = None
        self._png: dict[int, bytes] = {}

    # -- geometry -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) = (height, width) in cells."""
        return (int(self.values.shape[0]), int(self.values.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        rows, cols = self.shape
        return (cols * self.resolution_m, rows * self.resolution_m)

    def moved_to(self, origin_m: tuple[float, float]) -> OccupancyMap:
        """The same cells with the lower-left corner at ``origin_m`` (the file's kept)."""
        moved = OccupancyMap(self.values, self.resolution_m, origin_m, source=self.source)
        moved.map_origin_m = self.map_origin_m
        return moved

    def contains(self, x_m: float, y_m: float) -> bool:
        w, h = self.size_m
        x0, y0 = self.origin_m
        return x0 <= x_m <= x0 + w and y0 <= y_m <= y0 + h

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(col, row) of the cell holding a point, clamped to the map (``contains`` first)."""
        rows, cols = self.shape
        c = math.floor((x_m - self.origin_m[0]) / self.resolution_m)
        r = math.floor((y_m - self.origin_m[1]) / self.resolution_m)
        return (min(max(c, 0), cols - 1), min(max(r, 0), rows - 1))

    def center_of(self, col: int, row: int) -> tuple[float, float]:
        return (
            self.origin_m[0] + (col + 0.5) * self.resolution_m,
            self.origin_m[1] + (row + 0.5) * self.resolution_m,
        )

    def cell_problem(self, x_m: float, y_m: float) -> str | None:
        """Why a point cannot be a goal (``in an occupied cell ...``), or None."""
        if not self.contains(x_m, y_m):
            return None
        col, row = self.cell_of(x_m, y_m)
        value = int(self.values[row, col])
        if value >= 0 and value < 100:
            return None
        what = "occupied" if value >= 100 else "unknown"
        top = self.shape[0] - 1 - row
        return (
            f"is in an {what} cell of the map (cell x={col}, y={row}; "
            f"image column {col}, row {top} from the top)"
        )

    def clearance(self, x_m: float, y_m: float) -> float:
        """Metres from a point to the nearest occupied or unknown cell (0 inside one)."""
        if self._clearance is None:
            blocked = self.occupied | self.unknown
            if not blocked.any():
                self._clearance = np.full(self.shape, np.float32(np.inf), dtype=np.float32)
            else:
                edt = ndimage.distance_transform_edt(~blocked)
                metres = np.asarray(edt, dtype=np.float32) * np.float32(self.resolution_m)
                # from the cell centre to the nearest blocked cell's edge
                self._clearance = np.maximum(metres - np.float32(0.5 * self.resolution_m), 0)
        col, row = self.cell_of(x_m, y_m)
        return float(self._clearance[row, col])

    def nearest_free(self, x_m: float, y_m: float, clearance_m: float = 0.0) -> tuple[float, float]:
        """The centre of the free cell (with at least ``clearance_m`` around it) nearest to a
        point; the point itself when it qualifies. ``ValueError`` when the map has none."""
        self.clearance(x_m, y_m)
        assert self._clearance is not None
        good = self._clearance > clearance_m
        if not good.any():
            raise MapFormatError(
                f"image: the map has no free cell with {clearance_m:g} m of room around it"
            )
        col, row = self.cell_of(x_m, y_m)
        if self.contains(x_m, y_m) and good[row, col]:
            return (x_m, y_m)
        rows, cols = np.nonzero(good)
        xs = self.origin_m[0] + (cols + 0.5) * self.resolution_m
        ys = self.origin_m[1] + (rows + 0.5) * self.resolution_m
        k = int(np.argmin((xs - x_m) ** 2 + (ys - y_m) ** 2))
        return (float(xs[k]), float(ys[k]))

    # -- planning -------------------------------------------------------------------------
    def factor_for(self, max_cells: int = PLAN_MAX_CELLS) -> int:
        """The smallest block size whose merged grid has at most ``max_cells`` cells."""
        rows, cols = self.shape
        factor = 1
        while math.ceil(rows / factor) * math.ceil(cols / factor) > max_cells:
            factor += 1
        return factor

    def planning_grid(
        self,
        inflate_m: float,
        *,
        factor: int | None = None,
        max_cells: int = PLAN_MAX_CELLS,
        neighbourhood: int = 16,
    ) -> GridMap:
        """A :class:`GridMap` to plan on: blocked cells inflated by ``inflate_m`` at the
        map's own resolution, then (large maps, or ``factor`` > 1) merged into blocks of
        ``factor`` x ``factor`` cells. A block is free when any of its cells is, so doorways
        narrower than a block survive the merge; a block is occupied when any cell is."""
        from app.robot.map import GridMap

        if not (math.isfinite(inflate_m) and inflate_m >= 0):
            raise ValueError(f"inflate_m must be a non-negative number, got {inflate_m!r}")
        self.clearance(*self.origin_m)
        assert self._clearance is not None
        blocked = self.occupied | self.unknown
        free = ~blocked & (self._clearance > inflate_m)
        f = self.factor_for(max_cells) if factor is None else max(1, int(factor))
        occupied, unknown = self.occupied, self.unknown
        if f > 1:
            occupied = block_any(occupied, f)
            unknown = block_any(unknown, f) & ~occupied
            free = block_any(free, f)
        grid = GridMap(
            np.ascontiguousarray(occupied),
            self.resolution_m * f,
            self.origin_m,
            inflate_m,
            free=np.ascontiguousarray(free),
            unknown=np.ascontiguousarray(unknown),
            neighbourhood=neighbourhood,
        )
        grid.map_origin_m = self.map_origin_m
        return grid

    # -- the dashboard's picture ------------------------------------------------------------
    def grey(self) -> NDArray[np.uint8]:
        """Grey levels, top row first (map_saver's: free 254, occupied 0, unknown 205)."""
        vals = self.values[::-1, :]
        grey = (FREE_GREY - (vals.astype(np.int16) * FREE_GREY) // 100).astype(np.uint8)
        grey[vals < 0] = UNKNOWN_GREY
        grey[vals >= 100] = OCCUPIED_GREY
        return grey

    def png(self, max_px: int = 0) -> bytes:
        """The map as a greyscale PNG, top row first; scaled down (nearest cell) so that
        neither side exceeds ``max_px`` when that is positive. Encoded once per size."""
        rows, cols = self.shape
        step = 1 if max_px <= 0 else max(1, math.ceil(max(rows, cols) / max_px))
        cached = self._png.get(step)
        if cached is not None:
            return cached
        from PIL import Image

        grey = self.grey()
        if step > 1:  # keep the darkest (most occupied) cell of each block: walls stay
            r2, c2 = -(-rows // step) * step, -(-cols // step) * step
            padded = np.full((r2, c2), FREE_GREY, dtype=np.uint8)
            padded[:rows, :cols] = grey
            grey = padded[::step, ::step].copy()
            for i in range(step):
                for j in range(step):
                    np.minimum(grey, padded[i::step, j::step], out=grey)
        out = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(grey)).save(out, format="PNG")
        self._png[step] = out.getvalue()
        return self._png[step]
