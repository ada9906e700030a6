"""``abbra serve --map FILE.yaml [--start-pose X,Y,HEADING]``: the world of a ROS map file.

:func:`map_world` reads the map (a path, or the name of a map bundled in ``app/maps``, e.g.
``apartment``) into a :class:`World` in the map's own frame and picks the robot's start:
``--start-pose`` when given (it must be on a free cell of the map), else the free cell
nearest the frame's (0, 0) with room for the robot around it. Every problem is a
``ValueError`` whose message starts with the option (``--map: ...``, ``--start-pose: ...``).
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

from app.robot.driver import Pose
from app.robot.occupancy import MapFormatError
from app.robot.world import World

#: The default start keeps this much room around the robot's centre.
START_CLEARANCE_M = 0.45


def bundled_maps() -> list[str]:
    """Names of the maps shipped in ``app/maps`` (``apartment``)."""
    root = resources.files("app") / "maps"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def resolve_map(name_or_path: str) -> Path:
    """The YAML file of a path or of a bundled map's name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix in (".yaml", ".yml"):
        return path
    bundled = Path(str(resources.files("app") / "maps")) / f"{name_or_path}.yaml"
    if bundled.is_file():
        return bundled
    known = ", ".join(bundled_maps()) or "none"
    raise ValueError(f"--map: no such file {name_or_path!r} (bundled maps: {known})")


def parse_pose(text: str, option: str = "--start-pose") -> Pose:
    """``"x,y,heading"`` (metres, radians) -> :class:`Pose`; ``ValueError`` naming ``option``."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{option}: expected X,Y,HEADING (three numbers), got {text!r}")
    return Pose(values[0], values[1], values[2])


def start_pose(world: World, text: str | None) -> Pose:
    """The robot's start in ``world``: ``text`` (checked) or the default described above."""
    if text is None:
        try:
            x, y = world.free_point_near(0.0, 0.0, START_CLEARANCE_M)
        except (MapFormatError, ValueError) as exc:
            raise ValueError(f"--start-pose: no default start: {exc}") from exc
        return Pose(x, y, 0.0)
    pose = parse_pose(text)
    where = f"({pose.x_m:g}, {pose.y_m:g})"
    if not world.contains(pose.x_m, pose.y_m):
        raise ValueError(f"--start-pose: {where} is outside the map ({world.bounds_text})")
    problem = world.cell_problem(pose.x_m, pose.y_m)
    if problem is not None:
        raise ValueError(f"--start-pose: {where} {problem}")
    return pose


def map_world(name_or_path: str, start: str | None = None) -> tuple[World, Pose]:
    """The world of a map file and the robot's start pose on it."""
    path = resolve_map(name_or_path)
    try:
        world = World.load_map(path)
    except MapFormatError as exc:
        raise ValueError(f"--map: {exc}") from exc
    return world, start_pose(world, start)
