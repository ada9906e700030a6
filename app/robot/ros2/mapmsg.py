"""A ``nav_msgs/OccupancyGrid`` becomes the world map: a planning grid plus the world's walls.

An occupancy grid is ``width`` x ``height`` cells of ``resolution`` metres, row-major, cell
(0, 0) at ``info.origin`` (the lower-left corner, y up), each cell -1 (unknown) or an
occupancy probability 0..100. Cells at or above :data:`OCCUPIED_AT` are obstacles (the
``map_server`` threshold, so a SLAM map's "probably occupied" cells count), below it free,
-1 unknown (not plannable); the origin's yaw is ignored, as ``map_server`` does.

From there it is a map file's path: an :class:`~app.robot.occupancy.OccupancyMap` in the
map's own frame (a point read off RViz is the same point here), its planning grid (inflated
at full resolution, merged into blocks when large) and ``World.from_map``. :func:`world_map_of`
also warms the planner, so swapping the map in costs the control loop nothing.
"""

from __future__ import annotations

from concurrent.futures import Executor

import numpy as np
from numpy.typing import NDArray

from app.robot.driver import WorldMap
from app.robot.map import GridMap
from app.robot.occupancy import OccupancyMap
from app.robot.ros2.messages import OccupancyGrid, seconds_of
from app.robot.world import World

OCCUPIED_AT = 65
"""Occupancy (0..100) from which a cell is an obstacle (``map_server``'s 0.65 threshold)."""


def world_map_of(
    msg: OccupancyGrid,
    version: int,
    *,
    inflate_m: float = 0.4,
    resolution_m: float | None = None,
    source: str = "ROS map",
    builder: Executor | None = None,
) -> WorldMap:
    """The world map of one occupancy grid (``ValueError`` naming the field if malformed).

    ``builder`` (a process pool) builds the grid and the world away from this interpreter:
    the planning graph of a 384 x 384 map is half a second of numpy that holds the lock
    the control loop needs; only the last warm-up (big grids' sweep process) runs here.
    """
    info = msg.info
    # float32 on the wire: 0.05 arrives as 0.0500000007; seven digits give 0.05 back
    width, height, res = int(info.width), int(info.height), float(f"{info.resolution:.7g}")
    if width <= 0 or height <= 0:
        raise ValueError(f"map.info: width x height {width} x {height} is empty")
    if not res > 0:
        raise ValueError(f"map.info.resolution: {res} must be > 0")
    if len(msg.data) != width * height:
        raise ValueError(f"map.data: {len(msg.data)} cells, expected {width} x {height}")
    cells = np.asarray(msg.data, dtype=np.int8).reshape(height, width)
    origin = (float(info.origin.position.x), float(info.origin.position.y))
    factor = None if resolution_m is None else max(1, round(resolution_m / res))
    args = (cells, res, origin, inflate_m, factor, source)
    if builder is None:
        world, grid = build_world(*args)
    else:
        world, grid = builder.submit(build_world, *args).result()
    grid.warm()  # a no-op for what the builder warmed
    return WorldMap(world, grid, version, msg.header.frame_id, seconds_of(msg.header.stamp))


def build_world(
    cells: NDArray[np.int8],
    resolution_m: float,
    origin_m: tuple[float, float],
    inflate_m: float,
    factor: int | None,
    source: str,
) -> tuple[World, GridMap]:
    """The world and warmed planning grid of occupancy values (picklable in and out)."""
    values = np.where(cells < 0, -1, np.where(cells >= OCCUPIED_AT, 100, 0)).astype(np.int8)
    occupancy = OccupancyMap(values, resolution_m, origin_m, source=source)
    grid = occupancy.planning_grid(inflate_m, factor=factor)
    if int(np.count_nonzero(grid.free)) < grid.worker_nodes:
        grid.warm()  # big grids start their sweep process where they are used
    return World.from_map(occupancy), grid


def occupancy_of(grid: GridMap, frame_id: str = "map") -> OccupancyGrid:
    """The inverse, for the simulated base: 100 where ``grid.occupied``, -1 unknown, else 0."""
    from app.robot.ros2.messages import Header, MapMetaData, Point, Pose

    rows, cols = grid.shape
    cells = np.where(grid.occupied, 100, 0).astype(np.int8)
    cells[grid.unknown] = -1
    ox, oy = grid.origin_m
    info = MapMetaData(
        resolution=grid.resolution_m,
        width=cols,
        height=rows,
        origin=Pose(position=Point(ox, oy, 0.0)),
    )
    return OccupancyGrid(Header(frame_id=frame_id), info, cells.ravel().tolist())
