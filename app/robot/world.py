"""The world a robot lives in: size, walls and the objects it can sense.

A plain description shared by the simulation (which builds physics from it), the map (which
rasterises it into an occupancy grid) and the API (which shows it). Metres, x to the right,
y up; the lower-left corner is ``origin_m``: (0, 0) for a world of walls, the YAML ``origin``
for a world made from a ROS map file (:meth:`World.from_map`), so that its coordinates are
the map frame's (a point read off RViz is the same point here). Such a world keeps its
:class:`~app.robot.occupancy.OccupancyMap`: planning, clearance and target checks read the
map's cells, the simulation the walls outlining its occupied cells.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.robot.map import GridMap
    from app.robot.occupancy import OccupancyMap


ON_WALL_M = 0.05
"""A point closer than this to a wall is on it (no target, no start pose there)."""


@dataclass(frozen=True, slots=True)
class Wall:
    x0_m: float
    y0_m: float
    x1_m: float
    y1_m: float

    def as_list(self) -> list[float]:
        return [self.x0_m, self.y0_m, self.x1_m, self.y1_m]

    def distance_to(self, x_m: float, y_m: float) -> float:
        """Shortest distance from a point to this segment."""
        dx, dy = self.x1_m - self.x0_m, self.y1_m - self.y0_m
        length2 = dx * dx + dy * dy
        if length2 == 0.0:
            return math.hypot(x_m - self.x0_m, y_m - self.y0_m)
        u = ((x_m - self.x0_m) * dx + (y_m - self.y0_m) * dy) / length2
        u = max(0.0, min(1.0, u))
        return math.hypot(x_m - (self.x0_m + u * dx), y_m - (self.y0_m + u * dy))


@dataclass(frozen=True, slots=True)
class WorldObject:
    """Something the robot can sense (a colour marker) and maybe pick up."""

    name: str
    color: str
    position: tuple[float, float]
    known: bool = False
    """Whether the robot knows where it is before seeing it (``visit`` of a known marker)."""
    portable: bool = True
    """Whether the gripper can pick it up."""
    radius_m: float = 0.15


@dataclass(frozen=True, slots=True)
class World:
    size_m: tuple[float, float]
    walls: tuple[Wall, ...] = ()
    objects: tuple[WorldObject, ...] = ()
    boundary: bool = True
    """Whether the outer rectangle counts as walls."""
    origin_m: tuple[float, float] = (0.0, 0.0)
    """The lower-left corner (a map file's ``origin``)."""
    occupancy: OccupancyMap | None = field(default=None, compare=False, repr=False)
    """The map file's cells, for a world made from one."""

    def __post_init__(self) -> None:
        w, h = self.size_m
        if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
            raise ValueError(f"world size must be two positive numbers, got {self.size_m!r}")

    @property
    def width_m(self) -> float:
        return self.size_m[0]

    @property
    def height_m(self) -> float:
        return self.size_m[1]

    @property
    def bounds_text(self) -> str:
        """``x -10..9.2, y -10..9.2 m``: the extent, for messages."""
        (x0, y0), (w, h) = self.origin_m, self.size_m
        return f"x {x0:g}..{x0 + w:g}, y {y0:g}..{y0 + h:g} m"

    def all_walls(self) -> tuple[Wall, ...]:
        """The walls plus the outer boundary when :attr:`boundary` is set."""
        if not self.boundary:
            return self.walls
        (x0, y0), (w, h) = self.origin_m, self.size_m
        x1, y1 = x0 + w, y0 + h
        box = (
            Wall(x0, y0, x1, y0),
            Wall(x1, y0, x1, y1),
            Wall(x1, y1, x0, y1),
            Wall(x0, y1, x0, y0),
        )
        return self.walls + box

    def contains(self, x_m: float, y_m: float) -> bool:
        (x0, y0), (w, h) = self.origin_m, self.size_m
        return x0 <= x_m <= x0 + w and y0 <= y_m <= y0 + h

    def object(self, name: str) -> WorldObject | None:
        for o in self.objects:
            if o.name == name:
                return o
        return None

    def clearance(self, x_m: float, y_m: float) -> float:
        """Distance from a point to the nearest wall (boundary included); on a map, to the
        nearest occupied or unknown cell or the map's edge."""
        if self.occupancy is not None:
            (x0, y0), (w, h) = self.origin_m, self.size_m
            edge = min(x_m - x0, x0 + w - x_m, y_m - y0, y0 + h - y_m)
            return max(0.0, min(edge, self.occupancy.clearance(x_m, y_m)))
        return min((w.distance_to(x_m, y_m) for w in self.all_walls()), default=math.inf)

    def cell_problem(self, x_m: float, y_m: float) -> str | None:
        """Why a point of a map world cannot be a goal (an occupied or unknown cell, named)."""
        return None if self.occupancy is None else self.occupancy.cell_problem(x_m, y_m)

    def free_point_near(
        self, x_m: float, y_m: float, clearance_m: float = 0.45
    ) -> tuple[float, float]:
        """The point itself when it has ``clearance_m`` of room, else the centre of the
        nearest cell that has (where a robot may start)."""
        if self.occupancy is not None:
            return self.occupancy.nearest_free(x_m, y_m, clearance_m)
        if self.contains(x_m, y_m) and self.clearance(x_m, y_m) > clearance_m:
            return (x_m, y_m)
        raise ValueError(f"({x_m:g}, {y_m:g}) is not a free point of the world")

    @classmethod
    def build(
        cls,
        size_m: Sequence[float],
        walls: Sequence[Sequence[float]] = (),
        objects: Sequence[WorldObject] = (),
    ) -> World:
        if len(size_m) != 2:
            raise ValueError(f"world size must be [width, height], got {list(size_m)!r}")
        parsed = []
        for i, w in enumerate(walls):
            if len(w) != 4:
                raise ValueError(f"walls[{i}] must be [x0, y0, x1, y1], got {list(w)!r}")
            parsed.append(Wall(*(float(v) for v in w)))
        return cls(
            size_m=(float(size_m[0]), float(size_m[1])), walls=tuple(parsed), objects=tuple(objects)
        )

    @classmethod
    def from_grid(
        cls, grid: GridMap, objects: Sequence[WorldObject] = (), *, keep_origin: bool = False
    ) -> World:
        """A world whose walls are the outlines of a grid's occupied cells; the grid's extent
        is the boundary. Its lower-left corner is (0, 0), or with ``keep_origin`` the grid's
        ``origin_m`` (the grid's own frame)."""
        from app.robot.rosmap import grid_walls

        origin = grid.origin_m if keep_origin else (0.0, 0.0)
        ox, oy = grid.origin_m[0] - origin[0], grid.origin_m[1] - origin[1]
        walls = tuple(
            Wall(x0 - ox, y0 - oy, x1 - ox, y1 - oy)
            for x0, y0, x1, y1 in grid_walls(grid.occupied, grid.resolution_m, grid.origin_m)
        )
        return cls(size_m=grid.size_m, walls=walls, objects=tuple(objects), origin_m=origin)

    @classmethod
    def from_map(cls, occupancy: OccupancyMap, objects: Sequence[WorldObject] = ()) -> World:
        """The world of a map file, in the map's frame (see the module docstring)."""
        from app.robot.rosmap import grid_walls

        walls = tuple(
            Wall(*w)
            for w in grid_walls(occupancy.occupied, occupancy.resolution_m, occupancy.origin_m)
        )
        return cls(
            size_m=occupancy.size_m,
            walls=walls,
            objects=tuple(objects),
            origin_m=occupancy.origin_m,
            occupancy=occupancy,
        )

    @classmethod
    def load_map(cls, yaml_path: str | Path, objects: Sequence[WorldObject] = ()) -> World:
        """:meth:`from_map` of a ``map_server`` YAML file (``MapFormatError`` naming the field)."""
        from app.robot.rosmap import read_map

        return cls.from_map(read_map(yaml_path), objects)


def default_world() -> World:
    """The world ``abbra serve`` starts in: a small flat with a kitchen, a hall and rooms."""
    walls = [
        [8.0, 0.0, 8.0, 6.0],
        [8.0, 8.0, 8.0, 15.0],
        [0.0, 9.0, 5.0, 9.0],
        [12.0, 7.0, 20.0, 7.0],
        [14.0, 11.0, 14.0, 15.0],
    ]
    objects = [
        WorldObject("green-cup", "green", (17.5, 3.0)),
        WorldObject("red-ball", "red", (3.0, 12.5)),
        WorldObject("blue-box", "blue", (11.0, 12.0), known=True),
    ]
    return World.build((20.0, 15.0), walls, objects)
