"""A scenario's ``[world]``: a size and walls, or a ROS map file.

``[world] map = "FILE.yaml"`` (a ``map_server`` YAML, the path relative to the scenario file)
replaces ``size``/``walls``: the world is the map's, in the map's own frame (the YAML
``origin`` is the lower-left corner), and positions in the file are map coordinates. Points
(the robot's pose, objects, targets) must lie on the map; the robot's pose and the targets
must not be on occupied or unknown cells. Without ``[robot] pose`` the robot starts on the
free cell nearest the frame's (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.robot.mapfile import START_CLEARANCE_M
from app.robot.occupancy import MapFormatError, OccupancyMap
from app.robot.world import ON_WALL_M, World
from app.robot.world import Wall as WallSegment
from app.scenarios.fields import ScenarioError, _numbers, _string, _unknown

Wall = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class WorldSpec:
    size_m: tuple[float, float]
    walls: tuple[Wall, ...] = ()
    origin_m: tuple[float, float] = (0.0, 0.0)
    map_path: str | None = None
    occupancy: OccupancyMap | None = field(default=None, compare=False, repr=False)

    def contains(self, x_m: float, y_m: float) -> bool:
        (x0, y0), (w, h) = self.origin_m, self.size_m
        return x0 <= x_m <= x0 + w and y0 <= y_m <= y0 + h

    def describe(self) -> str:
        (x0, y0), (w, h) = self.origin_m, self.size_m
        if self.occupancy is None:
            return f"{w:g} x {h:g}"
        return f"the map: x {x0:g}..{x0 + w:g}, y {y0:g}..{y0 + h:g} m"

    def check_point(self, x_m: float, y_m: float, where: str, *, free: bool = False) -> None:
        """``ScenarioError`` when the point is outside the world or, with ``free``, on an
        occupied or unknown cell of the map, or on a wall."""
        if not self.contains(x_m, y_m):
            raise ScenarioError(
                f"{where}: ({x_m:g}, {y_m:g}) is outside the world ({self.describe()})"
            )
        if free and self.occupancy is not None:
            problem = self.occupancy.cell_problem(x_m, y_m)
            if problem is not None:
                raise ScenarioError(f"{where}: ({x_m:g}, {y_m:g}) {problem}")
        if free and self.occupancy is None:  # on a wall: as a task's target is refused
            walls = tuple(WallSegment(*w) for w in self.walls)
            world = World(self.size_m, walls, origin_m=self.origin_m)
            for i, wall in enumerate(world.all_walls()):
                if wall.distance_to(x_m, y_m) < ON_WALL_M:
                    which = f"walls[{i}]" if i < len(self.walls) else "the world's edge"
                    raise ScenarioError(f"{where}: ({x_m:g}, {y_m:g}) is on a wall ({which})")

    def default_pose(self) -> tuple[float, float, float]:
        """(1, 1, 0) on a world of walls; on a map the free cell nearest (0, 0)."""
        if self.occupancy is None:
            return (1.0, 1.0, 0.0)
        try:
            x, y = self.occupancy.nearest_free(0.0, 0.0, START_CLEARANCE_M)
        except MapFormatError as exc:
            raise ScenarioError(f"world.map: {exc}") from exc
        return (x, y, 0.0)


def base_dir(source: str) -> Path:
    """The folder a scenario's relative paths start from."""
    if source.startswith("bundled:"):
        from importlib import resources

        return Path(str(resources.files("app.scenarios")))
    path = Path(source)
    return path.parent if source and path.suffix else Path.cwd()


def parse_world(world: dict[str, Any], source: str, warnings: list[str]) -> WorldSpec:
    _unknown(world, {"size", "walls", "map"}, "world.", warnings)
    if "map" in world:
        for key in ("size", "walls"):
            if key in world:
                raise ScenarioError(f"world.{key}: give world.map or size/walls, not both")
        name = _string(world["map"], "world.map")
        path = Path(name) if Path(name).is_absolute() else base_dir(source) / name
        from app.robot.rosmap import read_map

        try:
            occ = read_map(path)
        except MapFormatError as exc:
            raise ScenarioError(f"world.map: {exc}") from exc
        return WorldSpec(occ.size_m, (), occ.origin_m, str(path), occ)
    if "size" not in world:
        raise ScenarioError("world.size: is required ([width, height] in metres, or world.map)")
    w, h = _numbers(world["size"], "world.size", 2)
    if w <= 0 or h <= 0:
        raise ScenarioError("world.size: must be two positive numbers")
    walls_v = world.get("walls", [])
    if not isinstance(walls_v, list):
        raise ScenarioError("world.walls: must be a list of [x0, y0, x1, y1]")
    walls: list[Wall] = []
    for i, wall in enumerate(walls_v):
        x0, y0, x1, y1 = _numbers(wall, f"world.walls[{i}]", 4)
        walls.append((x0, y0, x1, y1))
    return WorldSpec((w, h), tuple(walls))
