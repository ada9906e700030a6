"""ROS map_server maps (PGM + YAML) and worlds built from them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from app.robot.driver import DRIVE, DriveCommand, Pose
from app.robot.map import GridMap
from app.robot.rosmap import MapFormatError, grid_walls, read_map
from app.robot.sim import SimConfig, SimDriver
from app.robot.world import World

# 40 x 30 pixels at 0.25 m = 10 x 7.5 m: a frame of walls and a wall at x = 5 m from the
# bottom up to y = 5 m; a grey (unknown) patch in the top-right corner.
W, H = 40, 30


def image() -> np.ndarray:
    img = np.full((H, W), 254, dtype=np.uint8)  # free (white)
    img[0, :] = img[-1, :] = 0
    img[:, 0] = img[:, -1] = 0
    img[H - 20 :, 20] = 0  # rows counted from the top: the bottom 20 rows = y < 5 m
    img[1:4, W - 4 : W - 1] = 205  # unknown
    return img


def write_map(tmp: Path, ascii_pgm: bool = False, extra: str = "") -> Path:
    img = image()
    if ascii_pgm:
        body = "\n".join(" ".join(str(v) for v in row) for row in img)
        (tmp / "m.pgm").write_text(f"P2\n# a comment\n{W} {H}\n255\n{body}\n")
    else:
        (tmp / "m.pgm").write_bytes(
            f"P5\n# made by a test\n{W} {H}\n255\n".encode() + img.tobytes()
        )
    yaml = (
        "image: m.pgm\nresolution: 0.25\norigin: [-2.0, -1.0, 0.0]  # lower-left pixel\n"
        f"negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )
    path = tmp / "m.yaml"
    path.write_text(yaml)
    return path


@pytest.mark.parametrize("ascii_pgm", [False, True])
def test_pgm_reads_p5_and_p2(tmp_path: Path, ascii_pgm: bool) -> None:
    occ = read_map(write_map(tmp_path, ascii_pgm))
    img = image()[::-1]  # row 0 at the bottom
    assert occ.shape == (H, W) and occ.origin_m == (-2.0, -1.0)
    assert np.array_equal(occ.occupied, img == 0)
    assert np.array_equal(occ.unknown, img == 205)
    assert set(np.unique(occ.values)) == {-1, 0, 100}


def test_ros_map_grid_has_the_mapped_walls_with_y_up(tmp_path: Path) -> None:
    grid = GridMap.from_ros(write_map(tmp_path), inflate_m=0.3)
    assert grid.size_m == (10.0, 7.5)
    assert grid.map_origin_m == (-2.0, -1.0)
    assert grid.origin_m == (0.0, 0.0)
    assert grid.is_occupied(5.1, 1.0)  # the inner wall, bottom part
    assert not grid.is_occupied(5.1, 6.0)  # above its end
    assert grid.is_free(3.0, 3.0)
    assert not grid.is_free(5.1, 6.0 - 0.9)  # inflated end of the wall
    assert grid.unknown[-2, -2] and not grid.is_free(9.4, 7.1)  # grey = not plannable
    field = grid.distances_from(3.0, 1.0)
    assert math.isfinite(field.distance_to(7.0, 1.0))
    assert field.distance_to(7.0, 1.0) > 2 * math.hypot(2.0, 4.0)  # around the wall's end


def test_ros_map_can_keep_its_own_frame(tmp_path: Path) -> None:
    grid = GridMap.from_ros(write_map(tmp_path), keep_origin=True)
    assert grid.origin_m == (-2.0, -1.0)
    assert grid.is_occupied(3.1, 0.0)  # the inner wall at map x = 5 - 2


def test_negate_flips_the_meaning_of_grey(tmp_path: Path) -> None:
    assert GridMap.from_ros(write_map(tmp_path)).is_occupied(5.1, 1.0)
    path = tmp_path / "n.yaml"
    path.write_text((tmp_path / "m.yaml").read_text().replace("negate: 0", "negate: 1"))
    flipped = GridMap.from_ros(path)
    assert not flipped.is_occupied(5.1, 1.0) and flipped.is_occupied(3.0, 3.0)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("resolution: 0.25\norigin: [0, 0, 0]\n", "image"),
        ("image: m.pgm\norigin: [0, 0, 0]\n", "resolution"),
        ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
        ("image: m.pgm\nresolution: 0.25\norigin: 3\n", "origin"),
        ("image: m.pgm\nresolution: 0.25\norigin: [0, 0]\nmode: fancy\n", "mode"),
        ("image: m.pgm\nresolution: 0.25\norigin: [0, 0]\nnegate: 2\n", "negate"),
        ("image: m.pgm\nresolution: 0.25\norigin: [0, 0]\nfree_thresh: 0.9\n", "free_thresh"),
        ("image: nope.pgm\nresolution: 0.25\norigin: [0, 0]\n", "image"),
    ],
)
def test_bad_map_files_name_the_field(tmp_path: Path, text: str, field: str) -> None:
    write_map(tmp_path)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(MapFormatError, match=field):
        GridMap.from_ros(path)


def test_not_an_image_is_rejected(tmp_path: Path) -> None:
    write_map(tmp_path)
    (tmp_path / "m.pgm").write_bytes(b"\x89PNG....")
    with pytest.raises(MapFormatError, match="image: cannot read"):
        read_map(tmp_path / "m.yaml")


def test_grid_walls_outline_occupied_cells() -> None:
    occ = np.zeros((3, 4), dtype=bool)
    occ[1, 1:3] = True  # one 2 x 1 block
    walls = sorted(grid_walls(occ, 0.5))
    assert walls == sorted(
        [(0.5, 0.5, 1.5, 0.5), (0.5, 1.0, 1.5, 1.0), (0.5, 0.5, 0.5, 1.0), (1.5, 0.5, 1.5, 1.0)]
    )


def test_simulation_runs_in_a_world_built_from_a_ros_map(tmp_path: Path) -> None:
    grid = GridMap.from_ros(write_map(tmp_path))
    world = World.from_grid(grid)
    assert world.size_m == (10.0, 7.5)
    sim = SimDriver(world, Pose(3.0, 2.0, 0.0), SimConfig(seed=0))
    for k in range(200):
        sim.advance(0.05 * k)
        sim.apply({DRIVE: DriveCommand(1.0, 0.0)})
    assert sim.pose.x_m < 5.0 - 0.3 + 0.01  # stopped by the mapped wall


def test_coarser_resolution_merges_pixel_blocks(tmp_path: Path) -> None:
    grid = GridMap.from_ros(write_map(tmp_path), resolution_m=0.5)
    assert grid.resolution_m == 0.5
    assert grid.shape == (15, 20)
    assert grid.size_m == (10.0, 7.5)
    assert grid.is_occupied(5.1, 1.0)  # a one-pixel wall survives the merge
    assert grid.unknown[-2, -2] and grid.occupied[-1, -2]  # the frame wins over grey


def test_ray_casts_in_a_map_world_with_many_walls_match_a_brute_force_cast(
    tmp_path: Path,
) -> None:
    from app.robot.sim.rays import WallRays

    rng = np.random.default_rng(4)
    occ = rng.random((60, 80)) < 0.08  # speckle: hundreds of little wall outlines
    walls = grid_walls(occ, 0.1)
    assert len(walls) > 256
    world = World.build((8.0, 6.0), [list(w) for w in walls])
    rays = WallRays(world.all_walls())
    angles = [k * 0.3 for k in range(21)]
    fast = rays.cast(4.05, 3.05, angles, 2.0)
    from app.robot.sim import rays as rays_module

    saved = rays_module._PREFILTER_ABOVE
    rays_module._PREFILTER_ABOVE = 10**9
    try:
        brute = WallRays(world.all_walls()).cast(4.05, 3.05, angles, 2.0)
    finally:
        rays_module._PREFILTER_ABOVE = saved
    assert np.allclose(fast, brute)
