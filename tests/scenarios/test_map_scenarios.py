"""Scenarios on ROS map files: ``[world] map``, the map frame, the default start pose."""

from __future__ import annotations

import math
import shutil
from importlib import resources
from pathlib import Path

import pytest

from app.scenarios.loader import ScenarioError, load_scenario
from app.scenarios.runner import run_scenario

MAPS = Path(str(resources.files("app"))) / "maps"


def scenario_dir(tmp: Path, body: str, pose: str = "") -> Path:
    (tmp / "maps").mkdir()
    for name in ("apartment.yaml", "apartment.pgm"):
        shutil.copy(MAPS / name, tmp / "maps" / name)
    path = tmp / "s.toml"
    path.write_text(
        f'name = "t"\nduration_s = 120\n[world]\nmap = "maps/apartment.yaml"\n{pose}\n{body}'
    )
    return path


def test_the_bundled_map_scenario_runs_in_the_map_frame() -> None:
    s = load_scenario("ros-apartment")
    assert s.origin_m == (-6.0, -4.5) and s.size_m == pytest.approx((12.0, 9.0))
    assert s.map_path is not None and s.map_path.endswith("apartment.yaml")
    x, y, heading = s.pose  # no [robot] pose: the free cell nearest (0, 0), beside the wall
    assert heading == 0.0 and 0.4 < math.hypot(x, y) < 0.7
    result = run_scenario(s)
    assert result.order == ["kitchen", "box", "ball"]
    kitchen = next(t for t in result.tasks if t.label == "kitchen")
    assert kitchen.status == "completed" and not kitchen.late


def test_a_map_path_is_relative_to_the_scenario_file(tmp_path: Path) -> None:
    body = '[[tasks]]\nlabel = "a"\nkind = "goto"\ntarget = [-3.0, -3.5]\n'
    s = load_scenario(str(scenario_dir(tmp_path, body, "[robot]\npose = [-4.5, -1.0, 0.0]")))
    result = run_scenario(s)
    assert result.order == ["a"]
    assert result.trail[0][1:3] == pytest.approx((-4.5, -1.0), abs=0.05)


@pytest.mark.parametrize(
    ("pose", "body", "message"),
    [
        ("[robot]\npose = [0.0, 0.0, 0.0]", "", r"robot.pose: \(0, 0\) is in an occupied cell"),
        ("[robot]\npose = [-5.8, 0.0, 0.0]", "", r"robot.pose: \(-5.8, 0\) is in an unknown cell"),
        ("[robot]\npose = [9.0, 0.0, 0.0]", "", r"robot.pose: \(9, 0\) is outside the world"),
        ("", '[[tasks]]\nlabel = "a"\nkind = "goto"\ntarget = [5.8, 0.0]\n',
         r"tasks\[0\].target: \(5.8, 0\) is in an unknown cell of the map \(cell x=236"),
        ("", '[[tasks]]\nlabel = "a"\nkind = "goto"\ntarget = [3.5, 3.0]\n',
         r"tasks\[0\].target: \(3.5, 3\) is in an occupied cell"),
    ],
)  # fmt: skip
def test_points_on_blocked_cells_are_refused_naming_the_cell(
    tmp_path: Path, pose: str, body: str, message: str
) -> None:
    path = scenario_dir(tmp_path, body, pose)
    with pytest.raises(ScenarioError, match=message):
        run_scenario(load_scenario(str(path)))


def test_map_and_size_together_are_refused(tmp_path: Path) -> None:
    path = scenario_dir(tmp_path, "")
    path.write_text(path.read_text().replace("[world]\n", "[world]\nsize = [5.0, 5.0]\n"))
    with pytest.raises(ScenarioError, match=r"world.size: give world.map or size/walls"):
        load_scenario(str(path))


def test_a_missing_map_file_names_the_field(tmp_path: Path) -> None:
    path = scenario_dir(tmp_path, "")
    path.write_text(path.read_text().replace("maps/apartment.yaml", "maps/nope.yaml"))
    with pytest.raises(ScenarioError, match=r"world.map: .*nope\.yaml"):
        load_scenario(str(path))
