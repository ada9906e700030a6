"""``abbra scenario list | run``: exit codes, one JSON object, the three files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.scenarios.__main__ import main

DATA = Path(__file__).parent / "data"

BAD_DEADLINE = """
name = "bad"
[world]
size = [10.0, 10.0]
[[tasks]]
label = "a"
kind = "goto"
target = [1.0, 1.0]
[[tasks]]
label = "b"
kind = "goto"
target = [2.0, 2.0]
[[tasks]]
label = "c"
kind = "goto"
target = [3.0, 3.0]
deadline_s = -5
"""


def test_list_names_all_bundled_paper_scenarios(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("paper-1.1", "paper-2.6", "paper-3.5"):
        assert name in out


def test_bad_scenario_exits_2_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD_DEADLINE)
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "tasks[2].deadline_s: must be a positive number" in err


def test_target_inside_a_wall_exits_2_naming_the_task_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "wall.toml"
    bad.write_text(
        'name = "w"\n[world]\nsize = [10.0, 10.0]\nwalls = [[5.0, 0.0, 5.0, 10.0]]\n'
        '[[tasks]]\nlabel = "a"\nkind = "goto"\ntarget = [5.0, 4.0]\n'
    )
    assert main(["run", str(bad), "--json"]) == 2
    captured = capsys.readouterr()
    assert "tasks[0].target: (5, 4) is inside a wall" in captured.err
    assert captured.out == ""


def test_unknown_scenario_name_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "paper-9.9"]) == 2
    assert "paper-9.9" in capsys.readouterr().err


def test_json_prints_exactly_one_object_with_the_contract_fields(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(DATA / "pick-drop.toml"), "--json", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    data = json.loads(out)
    for key in ("scenario", "sim_time_s", "wall_time_s", "cycles", "order", "tasks",
                "timeline", "switches", "distance_m"):  # fmt: skip
        assert key in data
    assert data["scenario"] == "pick-drop"
    task = data["tasks"][0]
    for key in ("label", "kind", "status", "requested_t", "completed_t", "deadline_t", "late"):
        assert key in task
    for entry in data["timeline"]:
        assert set(entry) >= {"t", "resource", "task", "behavior"}
    assert any(e["task"] is None for e in data["timeline"])
    assert data["switches"]["drive"] >= 1
    for name in ("result.json", "trajectory.png", "winners.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert json.loads((tmp_path / "result.json").read_text())["order"] == data["order"]


def test_human_summary_without_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "paper-1.1"]) == 0
    out = capsys.readouterr().out
    assert "order:    blue, red" in out
    assert "matches" in out
