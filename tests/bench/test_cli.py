"""``abbra bench tsptw`` and ``abbra bench all``: JSON fields, errors, optional modules."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from app.bench.suite import table
from app.cli import main
from tests.bench.helpers import instance_text

TRAP = instance_text([[0, 1, 10], [1, 0, 10], [10, 10, 0]], [(0, 1000), (0, 100), (0, 10)])
FIELDS = {
    "policy", "reading", "instances", "tasks", "missed", "missed_pct",
    "travel_ratio_median", "lateness_total", "decision_ms_median", "per_instance",
}  # fmt: skip


@pytest.fixture
def data(tmp_path: Path) -> Path:
    folder = tmp_path / "Tiny"
    folder.mkdir()
    (folder / "trap.txt").write_text(TRAP)
    (tmp_path / "best_known_Tiny.txt").write_text(
        "# Instance Cost CV Permutation\ntrap.txt 31 0 2 1\n"
    )
    return folder


def test_json_summary_has_the_contract_fields(
    data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "tsptw", str(data), "--policy", "nearest", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= FIELDS
    assert (out["policy"], out["reading"], out["instances"], out["tasks"]) == (
        "nearest", "offline", 1, 2,
    )  # fmt: skip
    assert (out["missed"], out["missed_pct"]) == (1, 50.0)
    inst = out["per_instance"][0]
    assert {"name", "tasks", "missed", "travel", "best_known"} <= set(inst)
    assert (inst["name"], inst["travel"], inst["best_known"]) == ("trap", 1.0, 31.0)
    assert out["travel_ratio_median"] == round(1 / 31, 4)


def test_online_reading_and_explicit_best_known_file(
    data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bk = tmp_path / "mine.txt"
    bk.write_text("trap.txt 40 0\n")
    args = ["bench", "tsptw", str(data / "trap.txt"), "--policy", "edf", "--reading", "online"]
    assert main([*args, "--best-known", str(bk), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reading"] == "online"
    assert out["per_instance"][0]["best_known"] == 40.0
    assert out["missed"] == 0


def test_human_output_ends_with_a_summary_line(
    data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "tsptw", str(data), "--policy", "abbra-plus"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("trap")
    assert lines[-1].startswith("abbra-plus (offline): 1 instances, 2 tasks, missed 0")


def test_bad_instance_exits_2_naming_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("2\n0 1\n1 zero\n0 5\n0 5\n")
    assert main(["bench", "tsptw", str(bad), "--json"]) == 2
    err = capsys.readouterr().err
    assert "bad.txt:3: not a number" in err


def test_unknown_policy_exits_2(data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "tsptw", str(data), "--policy", "random"]) == 2
    assert "unknown policy 'random'" in capsys.readouterr().err


def test_bench_registers_the_auction_and_service_verbs(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    out = capsys.readouterr().out
    assert "auction" in out and "service" in out and "tsptw" in out


def test_bench_all_table_has_one_line_per_row() -> None:
    rows: list[dict[str, Any]] = [
        {"bench": "tsptw Dumas offline", "metric": "abbra", "value": "1 / 2 / 3", "unit": "",
         "target": None},
        {"bench": "sim", "metric": "speed-up", "value": 123.456, "unit": "x", "target": "> 10"},
    ]  # fmt: skip
    lines = table(rows).splitlines()
    assert len(lines) == 4
    assert "123.5" in lines[3] and "> 10" in lines[3]


def test_bench_all_runs_dumas_offline_first_and_marks_missing_sets(tmp_path: Path) -> None:
    from app.bench.suite import plan, tsptw_rows

    jobs = plan(quick=False)
    assert (jobs[0].set_name, jobs[0].reading) == ("Dumas", "offline")
    assert {j.policy for j in jobs} == {"abbra", "abbra-plus", "nearest", "edf", "slack", "ortools"}
    folder = tmp_path / "Dumas"
    folder.mkdir()
    (folder / "trap.txt").write_text(TRAP)
    logged: list[str] = []
    rows = tsptw_rows(tmp_path, quick=True, log=logged.append)
    dumas = [r for r in rows if r["bench"].startswith("tsptw Dumas offline")]
    assert len(dumas) == 6
    plus = next(r for r in dumas if r["metric"].startswith("abbra-plus"))
    assert plus["value"] == "0.00 / n/a / " + f"{plus['summary']['decision_ms_median']:.3f}"
    missing = [r for r in rows if "GendreauDumasExtended" in r["bench"]]
    assert missing and all(r["value"] == "not available (no data)" for r in missing)
