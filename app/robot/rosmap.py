"""ROS ``map_server`` maps: a YAML description plus a PGM image, read without extra dependencies.

The YAML (``map_server`` format) names the ``image`` (relative to the YAML file), the
``resolution`` (metres per pixel), the ``origin`` ``[x, y, yaw]`` of the lower-left pixel, and
how grey levels become occupancy: with ``negate: 0`` a pixel ``v`` (0..maxval) means occupancy
probability ``p = (maxval - v) / maxval`` (black = occupied); ``p > occupied_thresh`` is an
obstacle, ``p < free_thresh`` free, anything between unknown. The image's first row is the
*top* of the map, so rows are flipped to make row 0 the bottom (y up). The yaw is ignored, as
``map_server`` itself does for planning.

The PGM reader handles binary ``P5`` (8 or 16 bit) and ASCII ``P2``, with ``#`` comments in the
header. :func:`grid_walls` turns the occupied cells back into wall segments (the outlines of the
obstacles, collinear cell edges merged), which is how the simulation builds a world from a map.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from app.robot.map import GridMap

_MODES = ("trinary", "scale")


class MapFormatError(ValueError):
    """A map file is malformed; the message names the file and the field."""


def read_pgm(path: str | Path) -> NDArray[np.int64]:
    """A PGM image (P5 or P2) as a 2-D integer array, top row first."""
    return read_pgm_with_max(path)[0]


def read_pgm_with_max(path: str | Path) -> tuple[NDArray[np.int64], int]:
    """The pixels (top row first) and the image's maxval."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise MapFormatError(f"image: cannot read {p}: {exc.strerror or exc}") from exc
    magic = data[:2]
    if magic not in (b"P5", b"P2"):
        raise MapFormatError(f"image: {p} is not a PGM file (P2 or P5), magic {magic!r}")
    tokens: list[bytes] = []
    pos = 2
    while len(tokens) < 3:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if pos >= len(data):
            raise MapFormatError(f"image: {p} ends inside the PGM header")
        if data[pos : pos + 1] == b"#":
            while pos < len(data) and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos])
    try:
        width, height, maxval = (int(t) for t in tokens)
    except ValueError as exc:
        raise MapFormatError(f"image: {p} has a bad PGM header {tokens!r}") from exc
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapFormatError(f"image: {p} has bad size {width}x{height} or maxval {maxval}")
    count = width * height
    if magic == b"P5":
        body = data[pos + 1 :]  # exactly one whitespace byte after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = count * dtype.itemsize
        if len(body) < need:
            raise MapFormatError(f"image: {p} has {len(body)} pixel bytes, expected {need}")
        pixels = np.frombuffer(body[:need], dtype=dtype).astype(np.int64)
    else:
        text = re.sub(rb"#[^\n]*", b" ", data[pos:])
        try:
            values = [int(v) for v in text.split()]
        except ValueError as exc:
            raise MapFormatError(f"image: {p} has a non-integer pixel value") from exc
        if len(values) < count:
            raise MapFormatError(f"image: {p} has {len(values)} pixels, expected {count}")
        pixels = np.asarray(values[:count], dtype=np.int64)
    if int(pixels.max(initial=0)) > maxval:
        raise MapFormatError(f"image: {p} has a pixel above maxval {maxval}")
    return pixels.reshape(height, width), maxval


def _scalar(text: str) -> Any:
    text = text.strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text.startswith("[") and text.endswith("]"):
        inner = text[1:-1].strip()
        return [_scalar(v) for v in inner.split(",")] if inner else []
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def parse_simple_yaml(text: str) -> dict[str, Any]:
    """The flat ``key: value`` subset of YAML that map files use (lists as ``[a, b]``)."""
    out: dict[str, Any] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip() if "#" in raw else raw.strip()
        if not line or line == "---":
            continue
        key, sep, value = line.partition(":")
        if not sep or not key.strip():
            raise MapFormatError(f"line {lineno}: expected 'key: value', got {raw.strip()!r}")
        out[key.strip()] = _scalar(value)
    return out


def load_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise MapFormatError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    try:
        import yaml  # type: ignore[import-untyped]
    except ImportError:
        return parse_simple_yaml(text)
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


def load_ros_map(
    yaml_path: str | Path,
    inflate_m: float = 0.35,
    keep_origin: bool = False,
    resolution_m: float | None = None,
    neighbourhood: int = 16,
) -> GridMap:
    """Read a ``map_server`` YAML + PGM into a :class:`GridMap` (see the module docstring).

    ``resolution_m`` coarser than the file's merges square blocks of pixels (a block is
    occupied if any pixel is, unknown if any is unknown and none occupied), so a large
    0.05 m map plans at 0.1 m with a quarter of the cells.
    """
    path = Path(yaml_path)
    meta = load_yaml(path)
    image = meta.get("image")
    if not isinstance(image, str) or not image:
        raise MapFormatError(f"{path}: image is required (the PGM file name)")
    resolution = _number(meta, "resolution", path)
    if resolution <= 0:
        raise MapFormatError(f"{path}: resolution must be positive, got {resolution}")
    origin = meta.get("origin")
    if (
        not isinstance(origin, list)
        or len(origin) not in (2, 3)
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in origin)
    ):
        raise MapFormatError(f"{path}: origin must be [x, y, yaw], got {origin!r}")
    negate = _number(meta, "negate", path, 0)
    occupied_thresh = _number(meta, "occupied_thresh", path, 0.65)
    free_thresh = _number(meta, "free_thresh", path, 0.196)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise MapFormatError(
            f"{path}: occupied_thresh/free_thresh must satisfy 0 <= free <= occupied <= 1, "
            f"got {occupied_thresh}/{free_thresh}"
        )
    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise MapFormatError(f"{path}: mode must be one of {', '.join(_MODES)}, got {mode!r}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    pixels, maxval = read_pgm_with_max(image_path)
    value = pixels.astype(float) / maxval
    prob = value if negate else 1.0 - value
    prob = prob[::-1, :]  # image top row first -> row 0 at the bottom
    occupied = prob > occupied_thresh
    unknown = ~occupied & (prob >= free_thresh)
    return grid_from_cells(
        occupied,
        unknown,
        resolution,
        (float(origin[0]), float(origin[1])),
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
    """A :class:`GridMap` from occupied/unknown cells (row 0 at the bottom) of a ROS map.

    Shared by map files and ``nav_msgs/OccupancyGrid`` messages. ``resolution_m`` coarser
    than ``resolution`` merges square blocks of cells (see :func:`load_ros_map`).
    """
    from app.robot.map import GridMap

    if resolution_m is not None:
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise MapFormatError(f"resolution_m must be a positive number, got {resolution_m!r}")
        factor = max(1, round(resolution_m / resolution))
        if factor > 1:
            occupied = _block_any(occupied, factor)
            unknown = _block_any(unknown, factor) & ~occupied
            resolution *= factor
    grid_origin = origin if keep_origin else (0.0, 0.0)
    grid = GridMap(
        np.ascontiguousarray(occupied),
        resolution,
        grid_origin,
        inflate_m,
        unknown=np.ascontiguousarray(unknown),
        neighbourhood=neighbourhood,
    )
    grid.map_origin_m = origin
    return grid


def _block_any(cells: NDArray[np.bool_], factor: int) -> NDArray[np.bool_]:
    """Merge ``factor`` x ``factor`` blocks (padding the top/right edge with False)."""
    rows, cols = cells.shape
    r2, c2 = -(-rows // factor) * factor, -(-cols // factor) * factor
    padded = np.zeros((r2, c2), dtype=bool)
    padded[:rows, :cols] = cells
    return np.asarray(padded.reshape(r2 // factor, factor, c2 // factor, factor).any(axis=(1, 3)))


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
    out: list[tuple[int, int, int]] = []
    n = edges.shape[1]
    padded = np.zeros((edges.shape[0], n + 2), dtype=np.int8)
    padded[:, 1:-1] = edges
    diff = np.diff(padded, axis=1)
    starts = np.argwhere(diff == 1)
    ends = np.argwhere(diff == -1)
    for (line, s), (_, e) in zip(starts, ends, strict=True):
        out.append((int(line), int(s), int(e)))
    return out
