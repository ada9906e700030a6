"""Map files as ROS writes them: trinary and scale modes, negate, PGM and PNG, big maps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.robot.occupancy import OccupancyMap
from app.robot.rosmap import read_map
from app.robot.world import World

YAML = "image: {image}\nresolution: 0.1\norigin: [-1.0, -2.0, 0.0]\nnegate: {negate}\n"
THRESH = "occupied_thresh: 0.65\nfree_thresh: 0.196\n"


def write(tmp: Path, pixels: np.ndarray, name: str, extra: str = "", negate: int = 0) -> Path:
    Image.fromarray(pixels).save(tmp / name)
    path = tmp / "map.yaml"
    path.write_text(YAML.format(image=name, negate=negate) + THRESH + extra)
    return path


def strip() -> np.ndarray:
    """One row, top first: white (free), black (occupied), map_saver grey (unknown), mid grey."""
    return np.array([[254, 0, 205, 128]], dtype=np.uint8)


@pytest.mark.parametrize("suffix", ["pgm", "png"])
def test_trinary_free_occupied_unknown(tmp_path: Path, suffix: str) -> None:
    occ = read_map(write(tmp_path, strip(), f"m.{suffix}"))
    assert occ.values.tolist() == [[0, 100, -1, -1]]  # mid grey is between the thresholds


def test_scale_mode_keeps_in_between_greys_as_known_probabilities(tmp_path: Path) -> None:
    occ = read_map(write(tmp_path, strip(), "m.pgm", "mode: scale\n"))
    # 205: occ 0.196 rounds to 0; 128: occ 0.498 -> (0.498 - 0.196) / 0.454 * 100 = 67
    assert occ.values.tolist() == [[0, 100, 0, 67]]
    assert not occ.unknown.any() and occ.cell_problem(2.0 - 1.0 + 0.35, -2.0 + 0.05) is None


def test_raw_mode_reads_values_directly(tmp_path: Path) -> None:
    pixels = np.array([[0, 50, 100, 255]], dtype=np.uint8)
    occ = read_map(write(tmp_path, pixels, "m.pgm", "mode: raw\n"))
    assert occ.values.tolist() == [[0, 50, 100, -1]]


def test_negate_makes_white_occupied(tmp_path: Path) -> None:
    occ = read_map(write(tmp_path, strip(), "m.pgm", negate=1))
    assert occ.values.tolist() == [[100, 0, 100, -1]]  # 205 is light: occ 0.80


def test_sixteen_bit_pgm_scales_by_its_maxval(tmp_path: Path) -> None:
    body = np.array([[1000, 0, 800]], dtype=">u2").tobytes()
    (tmp_path / "m.pgm").write_bytes(b"P5\n3 1\n1000\n" + body)
    path = tmp_path / "map.yaml"
    path.write_text(YAML.format(image="m.pgm", negate=0) + THRESH)
    assert read_map(path).values.tolist() == [[0, 100, -1]]  # 800/1000: occ 0.2 is unknown


def test_png_alpha_is_unknown_in_scale_mode_and_averaged_in_trinary(tmp_path: Path) -> None:
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (255, 255, 255, 255)  # opaque white
    rgba[0, 1] = (255, 255, 255, 0)  # transparent white
    rgba[0, 2] = (0, 0, 0, 255)  # opaque black
    scale = read_map(write(tmp_path, rgba, "m.png", "mode: scale\n"))
    assert scale.values.tolist() == [[0, -1, 100]]
    trinary = read_map(write(tmp_path, rgba, "m.png"))
    # transparent white: shade (3 * 255 + 0) / 4 = 0.75 -> occ 0.25, between: unknown;
    # opaque black: shade 255 / 1020 = 0.25 -> occ 0.75, occupied
    assert trinary.values.tolist() == [[0, -1, 100]]


def test_colour_png_uses_the_mean_of_its_channels(tmp_path: Path) -> None:
    rgb = np.array([[[255, 255, 255], [255, 0, 0], [0, 0, 0]]], dtype=np.uint8)
    occ = read_map(write(tmp_path, rgb, "m.png"))
    assert occ.values.tolist() == [[0, 100, 100]]  # pure red: mean 85/255, occ 0.67


def room_map(door_m: float | None = 1.0, size: int = 200) -> OccupancyMap:
    """size x size cells at 0.05 m centred on (0, 0): a frame, a wall along y = 0..0.1 with a
    door around x = 0, and an unknown patch in the top-right corner."""
    values = np.zeros((size, size), dtype=np.int8)
    values[:2, :] = values[-2:, :] = 100
    values[:, :2] = values[:, -2:] = 100
    mid = size // 2
    values[mid : mid + 2, :] = 100
    if door_m is not None:
        half = round(door_m / 0.05 / 2)
        values[mid : mid + 2, mid - half : mid + half] = 0
    values[-40:-2, -40:-2] = -1  # an unmapped corner
    half_m = size * 0.05 / 2
    return OccupancyMap(values, 0.05, (-half_m, -half_m))


def test_cells_name_their_problem_in_the_map_and_image_grids() -> None:
    occ = room_map()
    assert occ.cell_problem(-4.0, -4.0) is None
    wall = occ.cell_problem(-4.0, 0.02)
    assert wall is not None and "occupied cell" in wall and "x=20, y=100" in wall
    assert "row 99 from the top" in wall
    grey = occ.cell_problem(4.5, 4.5)
    assert grey is not None and "unknown cell" in grey


def test_planning_grid_merges_big_maps_and_keeps_the_door() -> None:
    occ = room_map(size=400)  # 20 x 20 m at 0.05 m = 160,000 cells
    grid = occ.planning_grid(0.4, max_cells=10_000)  # -> blocks of 4 x 4 (0.2 m)
    assert grid.resolution_m == pytest.approx(0.2) and grid.shape == (100, 100)
    assert grid.origin_m == (-10.0, -10.0)
    field = grid.distances_from(0.0, -3.0)
    d = field.distance_to(0.0, 3.0)
    assert 6.0 <= d < 6.5  # through the door straight above
    closed = room_map(door_m=None, size=400).planning_grid(0.4, max_cells=10_000)
    assert math.isinf(closed.distances_from(0.0, -3.0).distance_to(0.0, 3.0))


def test_a_bounded_field_extends_to_far_cells_and_matches_a_complete_one() -> None:
    grid = room_map(size=400).planning_grid(0.4)
    near = grid.distances_from(-4.0, -4.0, reach_m=3.0)
    assert not near.complete
    d_far = near.grid_distance_to(4.0, 4.0 - 1.0)
    full = grid.distances_from(-4.0, -4.0, reach_m=math.inf)
    assert d_far == pytest.approx(full.grid_distance_to(4.0, 3.0))
    assert near.reach_m > 3.0


def test_start_pose_default_is_the_free_cell_nearest_the_frame_origin() -> None:
    world = World.from_map(room_map(door_m=None))  # (0, 0) lies on the middle wall
    x, y = world.free_point_near(0.0, 0.0)
    assert world.clearance(x, y) > 0.45
    assert abs(x) < 0.05 and 0.45 < abs(y) < 0.6
    assert world.free_point_near(-3.0, -3.0) == (-3.0, -3.0)


def test_world_from_a_map_keeps_the_frame() -> None:
    world = World.from_map(room_map())
    assert world.origin_m == (-5.0, -5.0) and world.size_m == (10.0, 10.0)
    assert world.contains(-4.9, 4.9) and not world.contains(5.1, 0.0)
    assert world.clearance(-4.0, 0.0) < 0.1
    assert world.bounds_text == "x -5..5, y -5..5 m"


def test_png_of_the_map_is_grey_top_row_first_and_scales_down() -> None:
    import io

    occ = room_map()
    full = Image.open(io.BytesIO(occ.png()))
    assert full.size == (200, 200) and full.mode == "L"
    px = np.asarray(full)
    assert px[0, 100] == 0 and px[50, 50] == 254 and px[10, 190] == 205
    small = Image.open(io.BytesIO(occ.png(max_px=64)))
    assert max(small.size) <= 64
    assert (np.asarray(small)[:, 32] == 0).any()  # the middle wall survives the scaling


def test_a_sweep_worker_process_gives_the_in_process_distances() -> None:
    occ = room_map(size=200)
    here = occ.planning_grid(0.4)
    there = occ.planning_grid(0.4)
    there.worker_nodes = 0  # every grid sweeps in a child process
    try:
        there.warm()
        assert there._worker is not None and here._worker is None
        a = here.distances_from(-4.0, -4.0, reach_m=math.inf)
        b = there.distances_from(-4.0, -4.0, reach_m=math.inf)
        assert np.array_equal(a.distances_m, b.distances_m)
        assert a.path_to(3.0, 3.0) == b.path_to(3.0, 3.0)
        bounded = there.distances_from(-4.0, -4.0, reach_m=2.0)
        assert bounded.grid_distance_to(3.0, 3.0) == pytest.approx(a.grid_distance_to(3.0, 3.0))
    finally:
        if there._worker is not None:
            there._worker.close()


def test_the_oracle_keeps_a_bounded_number_of_fields(monkeypatch: pytest.MonkeyPatch) -> None:
    from app.behaviors import navigation

    monkeypatch.setattr(navigation, "FIELD_CELLS_KEPT", 0)  # the floor: 16 fields
    grid = room_map(size=100).planning_grid(0.4)
    oracle = navigation.DistanceOracle(grid)
    goals = [(-1.5 + 0.2 * k, -1.0) for k in range(17)]
    for gx, gy in goals:
        oracle.field_to(gx, gy)
    assert not oracle.has_field(*goals[0]) and oracle.has_field(*goals[-1])
    assert sum(oracle.has_field(*g) for g in goals) == 16
