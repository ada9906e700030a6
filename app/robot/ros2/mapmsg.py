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

import numpy as np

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
) -> WorldMap:
    """The world map of one occupancy grid (``ValueError`` naming the field if malformed)."""
    info = msg.info
    # float32 on the wire: 0.05 arrives as 0.0500000007; seven digits give 0.05 back
    width, height, res = int(info.width), int(info.height), float(f"{info.resolution:.7g}")
    if width <= 0 or height <= 0:
        raise ValueError(f"map.info: width x height {width} x {height} is empty")
    if not res > 0:
        raise ValueError(f"map.info.resolution: {res} must be > 0")
    if len(msg.data) != width * height:
        raise ValueError(f"map.data: {len(msg.data)} cells, expected {width} x {height}")
    cells = np.asarray(msg.data, dtype=np.int16).reshape(height, width)
    values = np.where(cells < 0, -1, np.where(cells >= OCCUPIED_AT, 100, 0)).astype(np.int8)
    origin = (float(info.origin.position.x), float(info.origin.position.y))
    occupancy = OccupancyMap(values, res, origin, source=source)
    factor = None if resolution_m is None else max(1, round(resolution_m / res))
    grid = occupancy.planning_grid(inflate_m, factor=factor)
    grid.warm()
    world = World.from_map(occupancy)
    return WorldMap(world, grid, version, msg.header.frame_id, seconds_of(msg.header.stamp))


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
