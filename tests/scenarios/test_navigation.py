"""Getting around walls: by reacting without a map, by the planned path with one."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from app.scenarios.loader import load_scenario
from app.scenarios.runner import run_scenario

DATA = Path(__file__).parent / "data"


@pytest.mark.parametrize("file", ["serpentine-no-map.toml", "pocket-no-map.toml"])
def test_without_a_map_the_robot_follows_walls_to_the_goal(file: str) -> None:
    s = load_scenario(str(DATA / file))
    assert not s.map_known
    result = run_scenario(s)
    assert result.order == list(s.expect_order or ())
    assert result.sim_time_s < 120.0


def test_with_the_map_the_serpentine_is_a_planned_path_and_shorter() -> None:
    s = load_scenario(str(DATA / "serpentine-no-map.toml"))
    reacting = run_scenario(s)
    planned = run_scenario(dataclasses.replace(s, map_known=True))
    assert planned.order == ["end"]
    assert planned.distance_m < reacting.distance_m


def test_without_a_map_a_wall_met_again_at_the_same_spot_is_rounded_the_other_way() -> None:
    s = load_scenario(str(DATA / "loop-no-map.toml"))
    result = run_scenario(s)  # the first way round the wall leads back to where it was met
    assert result.order == ["west"], result.tasks
    assert result.sim_time_s < 200.0
