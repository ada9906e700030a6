"""The behavior library swaps in a map the robot published (a ROS 2 ``map``)."""

from __future__ import annotations

import pytest

from app.behaviors import Library
from app.robot.driver import DRIVE, Observation, Pose, WorldMap
from app.robot.map import GridMap
from app.robot.world import World
from app.tasks import TaskKind, TaskSpec


class Source:
    def __init__(self) -> None:
        self.map: WorldMap | None = None

    def world_map(self) -> WorldMap | None:
        return self.map


def wall_map(version: int) -> WorldMap:
    world = World.build((10.0, 6.0), [[5.0, 0.0, 5.0, 4.5]])
    return WorldMap(world, GridMap.from_world(world, inflate_m=0.4), version)


def goto(x: float, y: float) -> TaskSpec:
    return TaskSpec(f"t{x}-{y}", TaskKind.GOTO, "goto", 0.0, target=(x, y))


def test_the_library_plans_on_the_newest_map_from_its_source() -> None:
    source = Source()
    open_world = World(size_m=(200.0, 200.0), origin_m=(-100.0, -100.0))
    lib = Library(open_world, map_known=False, resources=(DRIVE,), map_source=source)
    obs = Observation(t_s=0.0, pose=Pose(2.0, 2.0, 0.0))
    lib.validate(goto(5.0, 2.0))  # no map yet: open space
    lib.validate(goto(-50.0, 2.0))
    snap = lib.snapshot(obs, 0.0)
    assert snap.oracle.distance(obs.pose, 8.0, 2.0) == pytest.approx(6.0)
    source.map = wall_map(1)
    snap = lib.snapshot(obs, 0.1)
    assert lib.map_version == 1 and lib.map_known and lib.world is source.map.world
    with pytest.raises(ValueError, match="target: \\(5, 2\\) is inside a wall"):
        lib.validate(goto(5.0, 2.0))
    with pytest.raises(ValueError, match="outside the world"):
        lib.validate(goto(-50.0, 2.0))
    around = snap.oracle.distance(obs.pose, 8.0, 2.0)
    assert around > 6.0 + 2.0  # up and over the wall's end at y = 4.5
    assert lib.snapshot(obs, 0.2).oracle.distance(obs.pose, 8.0, 2.0) == around
