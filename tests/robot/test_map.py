"""The occupancy grid and path distances, checked against distances worked out by hand."""

from __future__ import annotations

import itertools
import math
from functools import lru_cache

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.robot.map import GridMap
from app.robot.world import World, default_world


@lru_cache(maxsize=1)
def default_grid() -> GridMap:
    return GridMap.from_world(default_world())


def open_room() -> GridMap:
    return GridMap.from_world(World.build((10.0, 8.0)), resolution_m=0.1, inflate_m=0.35)


def test_open_room_distance_is_euclidean() -> None:
    field = open_room().distances_from(1.0, 1.0)
    assert field.distance_to(8.0, 6.0) == pytest.approx(math.hypot(7.0, 5.0), rel=0.01)
    assert field.distance_to(1.0, 7.0) == pytest.approx(6.0, rel=0.01)


@pytest.mark.parametrize(("dx", "dy"), [(7.0, 1.0), (5.0, 2.5), (3.0, 6.0), (6.0, 6.0)])
def test_grid_metric_is_within_three_percent_of_euclidean(dx: float, dy: float) -> None:
    field = open_room().distances_from(1.05, 1.05)
    assert field.grid_distance_to(1.05 + dx, 1.05 + dy) == pytest.approx(
        math.hypot(dx, dy), rel=0.03
    )


@pytest.mark.parametrize(("neighbourhood", "worst"), [(8, 0.083), (16, 0.028), (32, 0.014)])
def test_grid_metric_error_shrinks_with_the_neighbourhood(neighbourhood: int, worst: float) -> None:
    grid = GridMap.from_world(World.build((10.0, 8.0)), 0.1, 0.35, neighbourhood=neighbourhood)
    field = grid.distances_from(1.05, 1.05)
    errors = []
    for k in range(46):  # every degree from 0 to 45
        a = math.radians(k)
        d = 6.0
        x, y = grid.center_of(grid.cell_of(1.05 + d * math.cos(a), 1.05 + d * math.sin(a)))
        errors.append(field.grid_distance_to(x, y) / math.dist((1.05, 1.05), (x, y)) - 1.0)
    assert max(errors) <= worst
    assert max(errors) >= worst / 4  # and the coarser grids really are worse
    assert min(errors) >= -1e-9  # never shorter than the straight line


def test_unknown_neighbourhood_is_rejected() -> None:
    with pytest.raises(ValueError, match="neighbourhood"):
        GridMap.from_world(World.build((4.0, 4.0)), neighbourhood=12)


def test_boundary_and_walls_are_inflated() -> None:
    grid = GridMap.from_world(World.build((10.0, 8.0), [[5.0, 0.0, 5.0, 6.0]]), 0.1, 0.35)
    assert not grid.is_free(0.2, 4.0)  # 0.2 m from the boundary wall
    assert grid.is_free(0.5, 4.0)
    assert not grid.is_free(5.25, 3.0)  # 0.25 m from the inner wall
    assert grid.is_free(5.5, 3.0)
    assert grid.is_occupied(5.0, 3.0)
    assert not grid.is_occupied(5.5, 3.0)
    assert not grid.contains(-0.1, 3.0)
    assert not grid.is_free(11.0, 3.0)


def test_wall_forces_a_detour_around_its_end() -> None:
    # wall x = 5 from y = 0 to 6 in a 10 x 8 room; from (2, 1) to (8, 1) the robot must pass
    # the wall's end at (5, 6) with 0.35 m clearance: about 2 * hypot(3, 5.35) + the bend.
    world = World.build((10.0, 8.0), [[5.0, 0.0, 5.0, 6.0]])
    field = GridMap.from_world(world, 0.1, 0.35).distances_from(2.0, 1.0)
    detour = 2 * math.hypot(3.0, 5.35)
    assert field.distance_to(8.0, 1.0) == pytest.approx(detour, rel=0.03)
    assert field.distance_to(8.0, 1.0) >= detour - 0.05
    path = field.path_to(8.0, 1.0)
    assert path[0] == (2.0, 1.0) and path[-1] == (8.0, 1.0)
    assert max(y for _, y in path) > 6.0  # goes round the end of the wall
    assert 3 <= len(path) <= 8  # smoothed: hugs the rounded wall end, not one point per cell


def test_path_segments_stay_in_free_space() -> None:
    grid = GridMap.from_world(default_world())
    field = grid.distances_from(2.0, 2.0)
    for goal in [(3.0, 12.5), (17.5, 3.0), (11.0, 12.0), (18.0, 13.0)]:
        path = field.path_to(*goal)
        assert path, goal
        for (x0, y0), (x1, y1) in itertools.pairwise(path):
            assert grid.segment_free(x0, y0, x1, y1)
        length = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
        assert field.distance_to(*goal) == pytest.approx(length)
        assert field.distance_to(*goal) <= field.grid_distance_to(*goal) + 1e-9


def test_enclosed_goal_is_unreachable() -> None:
    box = [[6.0, 2.0, 9.0, 2.0], [9.0, 2.0, 9.0, 6.0], [9.0, 6.0, 6.0, 6.0], [6.0, 6.0, 6.0, 2.0]]
    field = GridMap.from_world(World.build((10.0, 8.0), box), 0.1, 0.35).distances_from(1, 1)
    assert field.distance_to(7.5, 4.0) == math.inf
    assert field.path_to(7.5, 4.0) == []
    assert field.distance_to(20.0, 4.0) == math.inf  # outside the map


def test_start_and_goal_inside_inflation_snap_to_free_cells() -> None:
    grid = open_room()
    field = grid.distances_from(0.1, 0.1)  # in the corner's inflation
    assert field.start_cell is not None
    assert grid.free[field.start_cell]
    d = field.distance_to(9.9, 0.1)  # the other corner's inflation
    assert 9.8 <= d <= 10.2  # 9.1 m between the snapped cells plus the two snaps
    path = field.path_to(9.9, 0.1)
    assert path[0] == (0.1, 0.1) and path[-1] == (9.9, 0.1)
    assert all(grid.is_free(x, y) for x, y in path[1:-1])


def test_sweeps_from_the_same_cell_are_reused() -> None:
    grid = open_room()
    a = grid.distances_from(3.01, 3.01)
    b = grid.distances_from(3.04, 3.02)
    assert a.distances_m is b.distances_m
    assert b.distance_to(3.04, 5.02) == pytest.approx(2.0)  # exact from the real start


def test_bad_resolution_is_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="resolution_m"):
        GridMap.from_world(default_world(), resolution_m=0.0)
    with pytest.raises(ValueError, match="start"):
        open_room().distances_from(math.nan, 1.0)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    walls=st.lists(
        st.tuples(*(st.floats(0.0, 6.0, allow_nan=False) for _ in range(4))), max_size=4
    ),
    start=st.tuples(st.floats(0.0, 6.0), st.floats(0.0, 4.0)),
    goal=st.tuples(st.floats(0.0, 6.0), st.floats(0.0, 4.0)),
)
def test_paths_in_random_worlds_are_free_and_bounded(
    walls: list[tuple[float, float, float, float]],
    start: tuple[float, float],
    goal: tuple[float, float],
) -> None:
    world = World.build((6.0, 4.0), [list(w) for w in walls])
    grid = GridMap.from_world(world, resolution_m=0.2, inflate_m=0.3)
    field = grid.distances_from(*start)
    d = field.distance_to(*goal)
    if math.isinf(d):
        assert field.path_to(*goal) == []
        return
    path = field.path_to(*goal)
    assert path[0] == start and path[-1] == goal
    inner = path[1:-1]
    for a, b in itertools.pairwise(inner):
        assert grid.segment_free(*a, *b)
    assert d >= math.dist(start, goal) - 1e-9
    # the grid distance runs between cell centres: allow the way to and from them
    assert field.start_cell is not None
    goal_cell = grid.nearest_free_cell(*goal)
    assert goal_cell is not None
    ends = math.dist(start, grid.center_of(field.start_cell))
    ends += math.dist(goal, grid.center_of(goal_cell))
    assert d <= field.grid_distance_to(*goal) + ends + 1e-6


def _segment_free_reference(grid: GridMap, x0: float, y0: float, x1: float, y1: float) -> bool:
    """Every half-cell sample of the segment on a free cell inside the grid (plain Python)."""
    n = max(2, math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.5 * grid.resolution_m)) + 1)
    for k in range(n):
        t = k * (1.0 / (n - 1))
        x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        r, c = grid.cell_of(x, y)
        rows, cols = grid.shape
        if not (0 <= r < rows and 0 <= c < cols) or not grid.free[r, c]:
            return False
    return True


@settings(max_examples=300, deadline=None)
@given(st.floats(-1.0, 21.0), st.floats(-1.0, 16.0), st.floats(-1.0, 21.0), st.floats(-1.0, 16.0))
def test_segment_free_agrees_with_a_plain_sampling_of_the_segment(
    x0: float, y0: float, x1: float, y1: float
) -> None:
    grid = default_grid()
    assert grid.segment_free(x0, y0, x1, y1) == _segment_free_reference(grid, x0, y0, x1, y1)
