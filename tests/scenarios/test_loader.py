"""Scenario files: DESIGN.md's format, and errors that name the field."""

from __future__ import annotations

import pytest

from app.scenarios.loader import ScenarioError, parse_scenario
from app.tasks import TaskKind

GOOD = """
name = "my-test"
seed = 1
duration_s = 900
map_known = true
late_policy = "drop"

[world]
size = [20.0, 15.0]
walls = [[5.0, 0.0, 5.0, 8.0]]

[robot]
pose = [1.0, 1.0, 0.0]
max_speed = 1.0
holding = "ball"

[[objects]]
name = "green"
color = "green"
position = [12.0, 9.0]

[[objects]]
name = "ball"
color = "red"
position = [2.0, 2.0]

[[tasks]]
label = "1"
kind = "goto"
target = [15.0, 3.0]
at_s = 0.0
deadline_s = 60.0
constraint = "critical"

[[tasks]]
label = "2"
kind = "find"
object = "green"
after = "1"

[expect]
order = ["1"]
missed = []
"""


def test_the_design_example_parses_with_every_field() -> None:
    s = parse_scenario(GOOD)
    assert (s.name, s.seed, s.duration_s, s.map_known, s.late_policy) == (
        "my-test", 1, 900.0, True, "drop",
    )  # fmt: skip
    assert s.size_m == (20.0, 15.0) and s.walls == ((5.0, 0.0, 5.0, 8.0),)
    assert s.pose == (1.0, 1.0, 0.0) and s.max_speed_mps == 1.0 and s.holding == "ball"
    one, two = s.tasks
    assert one.kind is TaskKind.GOTO and one.target == (15.0, 3.0) and one.deadline_s == 60.0
    assert two.kind is TaskKind.FIND and two.object == "green" and two.after == "1"
    assert s.expect_order == ("1",) and s.expect_missed == ()
    assert s.warnings == ()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("deadline_s = 60.0", "deadline_s = -5"),
            "tasks[0].deadline_s: must be a positive number",
        ),
        (('name = "my-test"', ""), "name: is required"),
        (("duration_s = 900", "duration_s = 0"), "duration_s: must be a positive number"),
        (('late_policy = "drop"', 'late_policy = "later"'), "late_policy: must be one of"),
        (("map_known = true", 'map_known = "yes"'), "map_known: must be true or false"),
        (("size = [20.0, 15.0]", "size = [20.0]"), "world.size: must be a list of 2 numbers"),
        (("walls = [[5.0, 0.0, 5.0, 8.0]]", "walls = [[5.0, 0.0, 5.0]]"), "world.walls[0]:"),
        (("pose = [1.0, 1.0, 0.0]", "pose = [30.0, 1.0, 0.0]"), "robot.pose: (30, 1) is outside"),
        (
            ("pose = [1.0, 1.0, 0.0]", "pose = [5.0, 4.0, 0.0]"),
            "robot.pose: (5, 4) is on a wall (walls[0])",
        ),
        (
            ("pose = [1.0, 1.0, 0.0]", "pose = [0.0, 9.0, 0.0]"),
            "robot.pose: (0, 9) is on a wall (the world's edge)",
        ),
        (('holding = "ball"', 'holding = "cup"'), "robot.holding: no object named 'cup'"),
        (('kind = "find"', 'kind = "fly"'), "tasks[1].kind: must be one of"),
        (('object = "green"\nafter', 'object = "grey"\nafter'), "tasks[1].object: no object"),
        (('after = "1"', 'after = "9"'), "tasks[1].after: no task labelled '9'"),
        (('label = "2"', 'label = "1"'), "tasks[1].label: '1' is used by another task"),
        (("target = [15.0, 3.0]", "target = [15.0]"), "tasks[0].target: must be a list of 2"),
        (('constraint = "critical"', 'constraint = "soft"'), "tasks[0].constraint: must be one"),
        (('order = ["1"]', 'order = ["7"]'), "expect.order[0]: no task labelled '7'"),
        (("seed = 1", "seed = 1.5"), "seed: must be an integer"),
        (("seed = 1", "seed = 1\ncolour = 3"), ""),
    ],
)
def test_bad_fields_are_named(change: tuple[str, str], message: str) -> None:
    old, new = change
    assert old in GOOD
    text = GOOD.replace(old, new, 1)
    if not message:  # unknown keys are warnings, not errors
        assert parse_scenario(text).warnings
        return
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    assert str(info.value).startswith(message), str(info.value)


def test_not_toml_is_reported() -> None:
    with pytest.raises(ScenarioError, match="not valid TOML"):
        parse_scenario("name = ")


def test_waiting_cycles_are_rejected() -> None:
    text = GOOD.replace("at_s = 0.0", 'after = "2"')
    with pytest.raises(ScenarioError, match=r"^tasks\[0\]\.after: waits on itself"):
        parse_scenario(text)
