"""ROS ``map_server`` map files: a YAML description plus an image (PGM, PNG, ...).

The YAML (the format ``map_saver`` writes) names the ``image`` (relative to the YAML file),
the ``resolution`` (metres per pixel), the ``origin`` ``[x, y, yaw]`` of the lower-left pixel,
and how a pixel becomes an occupancy value, exactly as ``nav2_map_server`` reads it:

* ``shade`` is the mean of the pixel's colour channels on 0..1 (grey images: the grey level),
  and ``occ = shade`` with ``negate: 1``, else ``occ = 1 - shade`` (black = occupied);
* ``mode: trinary`` (default): ``occ > occupied_thresh`` is 100 (occupied), ``occ <
  free_thresh`` is 0 (free), anything between is -1 (unknown). An alpha channel is averaged
  in with the colours, as map_server does;
* ``mode: scale``: a pixel that is not fully opaque is unknown; between the thresholds the
  value scales linearly from 0 to 100;
* ``mode: raw``: the value is the grey level itself (0..100; above 100 is unknown).

The image's first row is the *top* of the map, so rows are flipped (row 0 at the bottom,
``y`` up). The yaw is ignored, as ``map_server`` does for planning. Images are read with
Pillow (8- and 16-bit PGM, P2 and P5, PNG with or without alpha, anything Pillow opens).
:func:`grid_walls` turns occupied cells back into wall segments (the simulation's walls).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from app.robot.occupancy import MapFormatError, OccupancyMap

if TYPE_CHECKING:
    from app.robot.map import GridMap

MODES = ("trinary", "scale", "raw")

__all__ = [
    "MODES",
    "MapFormatError",
    "grid_from_cells",
    "grid_walls",
    "load_ros_map",
    "read_map",
    "read_shade",
]


def load_yaml(path: Path) -> dict[str, Any]:
    import yaml  # type: ignore[import-untyped]

    try:
        text = path.read_text()
    except OSError as exc:
        raise MapFormatError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MapFormatError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(loaded, dict):
        raise MapFormatError(f"{path}: expected a mapping of keys, got {type(loaded).__name__}")
    return loaded


def _number(meta: dict[str, Any], key: str, path: Path, default: float | None = None) -> float:
    value = meta.get(key, default)
    if value is None:
        raise MapFormatError(f"{path}: {key} is required")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapFormatError(f"{path}: {key} must be a number, got {value!r}")
    return float(value)


def read_shade(image_path: Path, *, alpha_in_shade: bool) -> tuple[NDArray[Any], NDArray[Any]]:
    """(shade on 0..1 as float32, opaque as bool), both top row first.

    ``alpha_in_shade`` averages the alpha channel in with the colours (trinary mode)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(image_path) as img:
            img.load()
            mode = img.mode
            has_alpha = mode in ("LA", "La", "RGBA", "RGBa", "PA") or "transparency" in img.info
            if mode.startswith("I") or mode == "F":  # 16-bit grey (PGM maxval > 255, PNG)
                grey = np.asarray(img, dtype=np.float32) / 65535.0
                return grey, np.ones(grey.shape, dtype=bool)
            rgba = np.asarray(img.convert("RGBA" if has_alpha else "RGB"))
    except FileNotFoundError as exc:
        raise MapFormatError(f"image: no such file {image_path}") from exc
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise MapFormatError(f"image: cannot read {image_path} as an image: {exc}") from exc
    colours = rgba[..., :3].astype(np.uint16).sum(axis=2, dtype=np.uint16)
    opaque = rgba[..., 3] == 255 if has_alpha else np.ones(colours.shape, dtype=bool)
    if has_alpha and alpha_in_shade:
        total = colours + rgba[..., 3]
        return (total.astype(np.float32) / (4 * 255.0)), opaque
    return (colours.astype(np.float32) / (3 * 255.0)), opaque


def occupancy_values(
    shade: NDArray[Any],
    opaque: NDArray[Any],
    *,
    mode: str,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> NDArray[np.int8]:
    """map_server's value per pixel (-1 unknown, 0..100), same layout as ``shade``."""
    if mode == "raw":
        raw = np.rint(shade * 255.0)
        return np.where(raw <= 100, raw, -1).astype(np.int8)
    occ = shade if negate else 1.0 - shade
    values = np.full(shade.shape, -1, dtype=np.int8)
    if mode == "scale":
        span = occupied_thresh - free_thresh
        between = (occ - free_thresh) / span * 100.0 if span > 0 else np.zeros_like(occ)
        values = np.rint(np.clip(between, 0, 100)).astype(np.int8)
        values[~opaque] = -1
        known = opaque
    else:
        known = np.ones(shade.shape, dtype=bool)
    values[known & (occ > occupied_thresh)] = 100
    values[known & (occ < free_thresh)] = 0
    return values


def read_map(yaml_path: str | Path) -> OccupancyMap:
    """Read a ``map_server`` YAML and its image into an :class:`OccupancyMap` (map frame)."""
    path = Path(yaml_path)
    meta = load_yaml(path)
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise MapFormatError(f"{path}: image is required (the image file name)")
    resolution = _number(meta, "resolution", path)
    if resolution <= 0:
        raise MapFormatError(f"{path}: resolution must be positive, got {resolution}")
    origin = meta.get("origin")
    if (
        not isinstance(origin, list)
        or len(origin) not in (2, 3)
        or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in origin
        )
    ):
        raise MapFormatError(f"{path}: origin must be [x, y, yaw], got {origin!r}")
    negate_v = meta.get("negate", 0)
    if negate_v not in (0, 1, True, False):
        raise MapFormatError(f"{path}: negate must be 0 or 1, got {negate_v!r}")
    occupied_thresh = _number(meta, "occupied_thresh", path, 0.65)
    free_thresh = _number(meta, "free_thresh", path, 0.196)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise MapFormatError(
            f"{path}: occupied_thresh/free_thresh must satisfy 0 <= free <= occupied <= 1, "
            f"got {occupied_thresh}/{free_thresh}"
        )
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise MapFormatError(f"{path}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    shade, opaque = read_shade(image_path, alpha_in_shade=mode == "trinary")
    values = occupancy_values(
        shade,
        opaque,
        mode=mode,
        negate=bool(negate_v),
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
    )
    return OccupancyMap(
        np.ascontiguousarray(values[::-1, :]),
        resolution,
        (float(origin[0]), float(origin[1])),
        source=str(path),
    )


def load_ros_map(
    yaml_path: str | Path,
    inflate_m: float = 0.35,
    keep_origin: bool = False,
    resolution_m: float | None = None,
    neighbourhood: int = 16,
) -> GridMap:
    """A planning :class:`GridMap` straight from a map file (see :meth:`GridMap.from_ros`)."""
    occ = read_map(yaml_path)
    return grid_from_cells(
        occ.occupied,
        occ.unknown,
        occ.resolution_m,
        occ.origin_m,
        inflate_m=inflate_m,
        keep_origin=keep_origin,
        resolution_m=resolution_m,
        neighbourhood=neighbourhood,
    )


def grid_from_cells(
    occupied: NDArray[np.bool_],
    unknown: NDArray[np.bool_],
    resolution: float,
    origin: tuple[float, float],
    *,
    inflate_m: float = 0.35,
    keep_origin: bool = False,
    resolution_m: float | None = None,
    neighbourhood: int = 16,
) -> GridMap:
    """A planning :class:`GridMap` from occupied/unknown cells (row 0 at the bottom), e.g. a
    ``nav_msgs/OccupancyGrid``; see :meth:`OccupancyMap.planning_grid`."""
    values = np.zeros(np.shape(occupied), dtype=np.int8)
    values[np.asarray(unknown, dtype=bool)] = -1
    values[np.asarray(occupied, dtype=bool)] = 100
    occ = OccupancyMap(values, resolution, origin)
    if not keep_origin:
        occ = occ.moved_to((0.0, 0.0))
    factor = 1
    if resolution_m is not None:
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise MapFormatError(f"resolution_m must be a positive number, got {resolution_m!r}")
        factor = max(1, round(resolution_m / occ.resolution_m))
    grid = occ.planning_grid(inflate_m, factor=factor, neighbourhood=neighbourhood)
    grid.map_origin_m = occ.map_origin_m
    return grid


def grid_walls(
    occupied: NDArray[np.bool_], resolution_m: float, origin_m: tuple[float, float] = (0.0, 0.0)
) -> list[tuple[float, float, float, float]]:
    """The outlines of the occupied cells as wall segments ``(x0, y0, x1, y1)``.

    Every cell edge between an occupied cell and a non-occupied one (or the grid's outside)
    is a wall; runs of such edges along a row or column merge into one segment.
    """
    occ = np.asarray(occupied, dtype=bool)
    rows, cols = occ.shape
    ox, oy = origin_m
    res = resolution_m
    padded = np.zeros((rows + 2, cols + 2), dtype=bool)
    padded[1:-1, 1:-1] = occ
    walls: list[tuple[float, float, float, float]] = []
    # horizontal edges: boundary k (0..rows) lies between padded rows k and k+1
    h_edges = padded[:-1, 1:-1] != padded[1:, 1:-1]
    for k, c0, c1 in _runs(h_edges):
        y = oy + k * res
        walls.append((ox + c0 * res, y, ox + c1 * res, y))
    # vertical edges: boundary k (0..cols) between padded columns k and k+1
    v_edges = (padded[1:-1, :-1] != padded[1:-1, 1:]).T
    for k, r0, r1 in _runs(v_edges):
        x = ox + k * res
        walls.append((x, oy + r0 * res, x, oy + r1 * res))
    return walls


def _runs(edges: NDArray[np.bool_]) -> list[tuple[int, int, int]]:
    """(line, start, end) of each run of True along the rows of ``edges``."""
    n = edges.shape[1]
    padded = np.zeros((edges.shape[0], n + 2), dtype=np.int8)
    padded[:, 1:-1] = edges
    diff = np.diff(padded, axis=1)
    starts = np.argwhere(diff == 1)
    ends = np.argwhere(diff == -1)
    return [(int(line), int(s), int(e)) for (line, s), (_, e) in zip(starts, ends, strict=True)]
