"""The world a robot lives in: size, walls and the objects it can sense.

A plain description shared by the simulation (which builds physics from it), the map (which
rasterises it into an occupancy grid) and the API (which shows it). Metres, origin at the
lower-left corner, x to the right, y up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from app.robot.map import GridMap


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
    """Where the lower-left corner is: (0, 0) unless the world is a map kept in its own frame
    (a ROS map's ``origin``)."""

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

    def all_walls(self) -> tuple[Wall, ...]:
        """The walls plus the outer boundary when :attr:`boundary` is set."""
        if not self.boundary:
            return self.walls
        x0, y0 = self.origin_m
        x1, y1 = x0 + self.size_m[0], y0 + self.size_m[1]
        box = (
            Wall(x0, y0, x1, y0),
            Wall(x1, y0, x1, y1),
            Wall(x1, y1, x0, y1),
            Wall(x0, y1, x0, y0),
        )
        return self.walls + box

    def contains(self, x_m: float, y_m: float) -> bool:
        x0, y0 = self.origin_m
        return x0 <= x_m <= x0 + self.size_m[0] and y0 <= y_m <= y0 + self.size_m[1]

    def object(self, name: str) -> WorldObject | None:
        for o in self.objects:
            if o.name == name:
                return o
        return None

    def clearance(self, x_m: float, y_m: float) -> float:
        """Distance from a point to the nearest wall (boundary included)."""
        return min((w.distance_to(x_m, y_m) for w in self.all_walls()), default=math.inf)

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
        """A world whose walls are the outlines of a grid's occupied cells (e.g. a ROS map).

        World coordinates start at the grid's lower-left corner (``grid.origin_m`` maps to
        (0, 0)) unless ``keep_origin``, which keeps the grid's own frame (the world's
        ``origin_m`` is then the grid's); the grid's extent is the boundary.
        """
        from app.robot.rosmap import grid_walls

        ox, oy = (0.0, 0.0) if keep_origin else grid.origin_m
        walls = tuple(
            Wall(x0 - ox, y0 - oy, x1 - ox, y1 - oy)
            for x0, y0, x1, y1 in grid_walls(grid.occupied, grid.resolution_m, grid.origin_m)
        )
        origin = grid.origin_m if keep_origin else (0.0, 0.0)
        return cls(size_m=grid.size_m, walls=walls, objects=tuple(objects), origin_m=origin)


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
