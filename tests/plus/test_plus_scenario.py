"""ABBRA-plus through the scenario runner: a lure the paper's auction falls for.

Four goals without deadlines lie just north of the robot; two goals with deadlines lie 10 m
east (``B``, due at 32 s) and 10 m west (``A``, due at 39 s). Nearest first, the paper's
auction takes the near goals until ``B`` turns urgent, and by then ``B`` and ``A`` cannot
both be reached: one is missed. Plus sees that serving a near goal first costs a deadline,
goes east, then west, then collects the near goals, and misses none.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.scenarios.__main__ import main
from app.scenarios.loader import ScenarioError, load_scenario, parse_scenario
from app.scenarios.runner import run_scenario

LURE = """
name = "plus-lure"
seed = 7
duration_s = 200
map_known = true
control_period_s = 0.1
{top}

[world]
size = [30.0, 30.0]

[robot]
pose = [15.0, 15.0, 0.0]
max_speed = 1.0

[[tasks]]
label = "A"
kind = "goto"
target = [5.0, 15.0]
deadline_s = 39.0

[[tasks]]
label = "B"
kind = "goto"
target = [25.0, 15.0]
deadline_s = 32.0
{task_b}

[[tasks]]
label = "L1"
kind = "goto"
target = [15.0, 19.0]

[[tasks]]
label = "L2"
kind = "goto"
target = [15.0, 21.0]

[[tasks]]
label = "L3"
kind = "goto"
target = [15.0, 23.0]

[[tasks]]
label = "L4"
kind = "goto"
target = [15.0, 25.0]
"""


def lure_file(tmp_path: Path, top: str = "", task_b: str = "") -> Path:
    path = tmp_path / "lure.toml"
    path.write_text(LURE.format(top=top, task_b=task_b), encoding="utf-8")
    return path


def run_json(path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> dict[str, object]:
    assert main(["run", str(path), "--json", *extra]) == 0
    data = json.loads(capsys.readouterr().out)
    assert isinstance(data, dict)
    return data


def test_paper_auction_is_lured_and_misses_a_deadline_that_plus_meets(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = lure_file(tmp_path)
    paper = run_json(path, capsys, "--bidding", "paper")
    plus = run_json(path, capsys, "--bidding", "plus")
    assert paper["bidding"] == "paper" and plus["bidding"] == "plus"
    assert paper["order"][:2] == ["L1", "L2"]  # type: ignore[index]
    assert len(paper["missed"]) == 1  # type: ignore[arg-type]
    assert plus["missed"] == []
    assert plus["order"] == ["B", "A", "L1", "L2", "L3", "L4"]
    for t in plus["tasks"]:  # type: ignore[attr-defined]
        assert t["status"] == "completed" and not t["late"], t


def test_the_file_can_ask_for_plus_and_the_command_line_can_overrule_it(tmp_path: Path) -> None:
    scenario = load_scenario(str(lure_file(tmp_path, top='bidding = "plus"')))
    assert scenario.bidding == "plus"
    by_file = run_scenario(scenario)
    assert by_file.bidding == "plus" and by_file.missed == []
    overruled = run_scenario(scenario, "paper")
    assert overruled.bidding == "paper" and len(overruled.missed) == 1


def test_a_task_may_bid_plus_alone_in_a_paper_scenario(tmp_path: Path) -> None:
    scenario = load_scenario(str(lure_file(tmp_path, task_b='bidding = "plus"')))
    assert scenario.bidding == "paper"
    assert [t.bidding for t in scenario.tasks] == [None, "plus", None, None, None, None]
    result = run_scenario(scenario)
    assert result.bidding == "mixed"


@pytest.mark.parametrize(
    ("top", "task_b", "field"),
    [('bidding = "fast"', "", "bidding:"), ("", "bidding = 3", "tasks[1].bidding:")],
)
def test_a_bad_bidding_in_a_file_names_the_field(
    top: str, task_b: str, field: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = LURE.format(top=top, task_b=task_b)
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text)
    assert str(err.value).startswith(field)
    assert "'paper', 'plus'" in str(err.value)
    bad = tmp_path / "bad.toml"
    bad.write_text(text, encoding="utf-8")
    assert main(["run", str(bad)]) == 2
    assert field in capsys.readouterr().err


def test_run_scenario_refuses_an_unknown_bidding(tmp_path: Path) -> None:
    scenario = load_scenario(str(lure_file(tmp_path)))
    with pytest.raises(ScenarioError, match=r"^bidding:"):
        run_scenario(scenario, "fast")


@pytest.mark.parametrize("name", ["paper-2.2", "paper-3.3"])
def test_plus_keeps_the_papers_orders_where_deadlines_decide(name: str) -> None:
    result = run_scenario(load_scenario(name), "plus")
    assert result.bidding == "plus"
    assert result.matches_expect() is True, (result.order, result.missed)
