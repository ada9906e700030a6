"""Occupancy grids from the robot become the world map, whenever they are published."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from cyclonedds.util import duration

from app.robot.map import GridMap
from app.robot.ros2 import Ros2Config, Ros2Driver
from app.robot.ros2 import messages as msg
from app.robot.ros2.mapmsg import occupancy_of, world_map_of
from app.robot.world import World
from tests.ros2.conftest import FakeClock, Peer, apoll


def grid_msg(
    width: int, height: int, origin: tuple[float, float], wall_col: int
) -> msg.OccupancyGrid:
    cells = np.zeros((height, width), dtype=np.int8)
    cells[:, wall_col] = 100
    cells[0, 0] = -1
    return msg.OccupancyGrid(
        header=msg.Header(msg.stamp_of(12.5), "map"),
        info=msg.MapMetaData(
            resolution=0.1,
            width=width,
            height=height,
            origin=msg.Pose(msg.Point(origin[0], origin[1], 0.0)),
        ),
        data=cells.ravel().tolist(),
    )


def test_an_occupancy_grid_keeps_its_frame_and_marks_walls_and_unknown_cells() -> None:
    wm = world_map_of(grid_msg(40, 30, (-2.0, -1.5), wall_col=20), version=3, inflate_m=0.2)
    assert wm.version == 3 and wm.frame_id == "map" and wm.stamp_s == 12.5
    grid, world = wm.grid, wm.world
    assert grid.resolution_m == 0.1 and grid.origin_m == (-2.0, -1.5)
    assert world.origin_m == (-2.0, -1.5) and world.size_m == pytest.approx((4.0, 3.0))
    assert grid.is_occupied(0.05, 0.0)  # column 20 spans x in [0.0, 0.1)
    assert not grid.is_occupied(-1.0, 0.0) and grid.is_free(-1.0, 0.0)
    assert not grid.is_free(-1.95, -1.45)  # the unknown corner
    assert world.contains(-1.9, -1.4) and not world.contains(-2.1, 0.0)
    # the wall splits the map: going around is impossible, so the path is infinite
    field = grid.distances_from(-1.0, 0.0)
    assert field.distance_to(1.0, 0.0) == float("inf")
    assert field.distance_to(-1.0, 1.0) == pytest.approx(1.0)


def test_a_grid_round_trips_through_the_message() -> None:
    world = World.build((3.0, 2.0), [[1.5, 0.0, 1.5, 1.2]])
    grid = GridMap.from_world(world, inflate_m=0.0)
    back = world_map_of(occupancy_of(grid), version=1, inflate_m=0.0).grid
    assert np.array_equal(back.occupied, grid.occupied)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"width": 0}, "map.info"),
        ({"resolution": 0.0}, "map.info.resolution"),
        ({"data": [0, 0, 0]}, "map.data"),
    ],
)
def test_a_malformed_grid_is_refused_naming_the_field(change: dict, field: str) -> None:
    m = grid_msg(4, 3, (0.0, 0.0), wall_col=1)
    for k, v in change.items():
        setattr(m if k == "data" else m.info, k, v)
    with pytest.raises(ValueError, match=rf"^{field}:"):
        world_map_of(m, version=1)


async def _map_version(driver: Ros2Driver, version: int) -> bool:
    await driver.read(0.0)
    wm = driver.world_map()
    return wm is not None and wm.version == version


async def test_a_map_published_before_start_reaches_a_late_driver_and_a_new_one_replaces_it(
    ros_config: Ros2Config, peer: Peer
) -> None:
    peer.map_w.write(grid_msg(40, 30, (0.0, 0.0), wall_col=20))
    time.sleep(0.05)
    driver = Ros2Driver(
        ros_config.__class__(domain_id=ros_config.domain_id, connect_timeout_s=0.05)
    )
    await driver.start()
    assert driver.world_map() is None or driver.world_map().version == 1  # type: ignore[union-attr]
    assert await apoll(lambda: _map_version(driver, 1))
    first = driver.world_map()
    assert first is not None and first.grid.is_occupied(2.05, 1.0)
    peer.map_w.write(grid_msg(50, 30, (-1.0, 0.0), wall_col=5))  # published after start
    assert await apoll(lambda: _map_version(driver, 2))
    second = driver.world_map()
    assert second is not None and second.world.origin_m == (-1.0, 0.0)
    assert second.grid.is_occupied(-0.45, 1.0) and not second.grid.is_occupied(2.05, 1.0)
    bad = grid_msg(4, 3, (0.0, 0.0), wall_col=1)
    bad.data = [0]
    peer.map_w.write(bad)

    async def refused() -> bool:
        await driver.read(0.0)
        driver.world_map()
        return driver.info()["map_errors"] == 1

    assert await apoll(refused)
    assert driver.world_map() is second  # the bad map changed nothing
    await driver.close()


async def test_maps_republished_quickly_are_taken_at_most_once_per_interval(
    ros_config: Ros2Config, peer: Peer
) -> None:
    clock = FakeClock()
    config = Ros2Config(domain_id=ros_config.domain_id, connect_timeout_s=0.05, map_interval_s=5)
    driver = Ros2Driver(config, clock=clock)
    await driver.start()
    peer.map_w.write(grid_msg(40, 30, (0.0, 0.0), wall_col=20))
    assert await apoll(lambda: _map_version(driver, 1))
    for col in (5, 6, 7):  # a SLAM node refining its map
        peer.map_w.write(grid_msg(40, 30, (0.0, 0.0), wall_col=col))
    assert peer.map_w.wait_for_acks(duration(seconds=10))  # all in the driver's reader
    await driver.read(0.0)
    assert driver.info()["map"] >= 2  # taken (the reader keeps only the newest)...
    assert driver.world_map().version == 1  # type: ignore[union-attr]  # ...not yet used
    clock.t += 5.0
    assert await apoll(lambda: _map_version(driver, 2))
    newest = driver.world_map()
    assert newest is not None and newest.grid.is_occupied(0.75, 1.0)  # column 7, the last
    await driver.close()


async def test_a_volatile_map_publisher_is_heard_and_a_latched_map_counts_once(
    ros_config: Ros2Config, peer: Peer
) -> None:
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    from app.robot.ros2.dds import default_qos

    config = Ros2Config(domain_id=ros_config.domain_id, connect_timeout_s=0.05, map_interval_s=0)
    driver = Ros2Driver(config)
    await driver.start()
    peer.map_w.write(grid_msg(40, 30, (0.0, 0.0), wall_col=20))  # latched: both readers
    assert await apoll(lambda: _map_version(driver, 1))
    assert peer.map_w.wait_for_acks(duration(seconds=10))
    await driver.read(0.0)
    assert driver.info()["map"] == 1
    dp = peer.dds.participant
    volatile = DataWriter(dp, Topic(dp, config.topic("map"), msg.OccupancyGrid), default_qos())
    assert await apoll(lambda: _matched(volatile))
    volatile.write(grid_msg(40, 30, (0.0, 0.0), wall_col=3))  # rclpy's default QoS
    assert await apoll(lambda: _map_version(driver, 2))
    newest = driver.world_map()
    assert newest is not None and newest.grid.is_occupied(0.35, 1.0)
    assert driver.info()["map"] == 2
    await driver.close()


async def _matched(writer: Any) -> bool:
    return bool(writer.get_matched_subscriptions())
