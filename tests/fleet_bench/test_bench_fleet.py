"""``abbra bench fleet`` / ``abbra bench report``: the VRPTW parser and best-known costs on
real Solomon files, every policy through the CLI with --json, the JSON contract fields."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from app.bench.instances import InstanceError
from app.bench.vrptw import best_known, load_vrptw, parse_vrptw
from app.cli import main

DATA = Path(__file__).parent / "data"
C101 = DATA / "C101.25.3.vrptw"
FIELDS = {
    "policy", "reading", "instances", "tasks", "robots_total", "missed", "missed_pct",
    "travel_ratio_median", "decision_ms_median", "per_instance",
}  # fmt: skip
PER_INSTANCE = {"name", "tasks", "robots", "missed", "travel", "best_known"}


def test_parser_reads_a_real_solomon_file_and_its_best_known_tour() -> None:
    inst = load_vrptw(C101)
    assert (inst.name, inst.robots, inst.n_tasks, inst.klass) == ("C101.25.3", 3, 25, "C1")
    assert inst.depot == (40.0, 50.0) and inst.horizon == 1236.0
    assert inst.points[0] == (45.0, 68.0) and (inst.ready[0], inst.due[0]) == (912.0, 967.0)
    assert set(inst.service) == {90.0} and inst.scale == 10.0
    assert inst.best_known == pytest.approx(191.3)  # 1913 in the .tour name over SCALE 10


def test_best_known_takes_the_cheapest_tour_and_exact_2d_scale(tmp_path: Path) -> None:
    shutil.copy(C101, tmp_path / C101.name)
    (tmp_path / "C101.25.3.2000.tour").write_text("")
    (tmp_path / "C101.25.3.1900.tour").write_text("")
    (tmp_path / "C101.25.30.1.tour").write_text("")  # another K: not this instance's
    assert best_known(tmp_path / C101.name, 10.0) == pytest.approx(190.0)
    text = C101.read_text().replace("SCALE : 10\n", "").replace("FLOOR_2D", "EXACT_2D")
    assert parse_vrptw(text, "X.25.3.vrptw").scale == 1000.0


def test_parser_errors_name_the_file_and_the_problem() -> None:
    text = C101.read_text()
    with pytest.raises(
        InstanceError, match=r"bad\.vrptw: NODE_COORD_SECTION has no row for node 26"
    ):
        parse_vrptw(text.replace("\n26 25 52\n", "\n"), "bad.vrptw")
    with pytest.raises(InstanceError, match=r"bad\.vrptw:11: expected 'id x y'"):
        parse_vrptw(text.replace("\n2 45 68\n", "\n2 45\n"), "bad.vrptw")
    with pytest.raises(InstanceError, match="before ready"):
        parse_vrptw(text.replace("\n2 912 967", "\n2 967 912"), "w.vrptw")


def run(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    assert main(["bench", "fleet", *args, "--json"]) == 0
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    return out


@pytest.mark.parametrize("policy", ["abbra-fleet", "greedy-insertion", "nearest"])
@pytest.mark.parametrize("reading", ["offline", "online"])
def test_each_policy_through_the_cli(
    policy: str, reading: str, capsys: pytest.CaptureFixture[str]
) -> None:
    out = run(capsys, str(C101), "--policy", policy, "--reading", reading)
    assert set(out) >= FIELDS
    assert (out["policy"], out["reading"], out["instances"], out["tasks"]) == (
        policy, reading, 1, 25,
    )  # fmt: skip
    assert out["robots_total"] == 3
    (r,) = out["per_instance"]
    assert set(r) >= PER_INSTANCE and r["best_known"] == pytest.approx(191.3)
    assert r["served"] + r["missed"] == 25 and r["late"] == 0
    assert r["travel"] > 0 and out["decision_ms_median"] > 0
    if policy != "nearest":  # insertion plans never arrive late, nor drop the easy ones
        assert r["missed"] <= (0 if reading == "offline" else 3)


def test_abbra_fleet_meets_every_deadline_of_c101_25_offline_near_the_best_tour(
    capsys: pytest.CaptureFixture[str],
) -> None:
    (r,) = run(capsys, str(C101))["per_instance"]
    assert r["missed"] == 0 and r["travel"] <= 1.1 * 191.3


def test_pyvrp_offline_and_online_with_a_short_limit(capsys: pytest.CaptureFixture[str]) -> None:
    off = run(capsys, str(C101), "--policy", "pyvrp", "--pyvrp-seconds", "0.2")
    assert off["pyvrp_seconds"] == 0.2 and off["missed"] == 0
    assert off["per_instance"][0]["travel"] <= 1.1 * 191.3
    on = run(capsys, str(C101), "--policy", "pyvrp", "--reading", "online",
             "--pyvrp-seconds", "0.05")  # fmt: skip
    (r,) = on["per_instance"]
    assert r["served"] + r["missed"] == 25 and r["late"] == 0 and r["awards"] >= r["served"]


def test_robots_option_and_folders(capsys: pytest.CaptureFixture[str]) -> None:
    out = run(capsys, str(DATA), "--policy", "greedy-insertion", "--robots", "2")
    assert out["instances"] == 2 and out["robots_total"] == 4 and out["robots_override"] == 2
    assert [r["name"] for r in out["per_instance"]] == ["C101.25.3", "R101.25.8"]
    assert set(out["by_class"]) == {"C1", "R1"} and set(out["by_size"]) == {"25"}


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["bench", "fleet", str(C101), "--policy", "magic"]) == 2
    assert main(["bench", "fleet", str(C101), "--robots", "0"]) == 2
    assert main(["bench", "fleet", str(tmp_path / "none.vrptw")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_report_tables_and_plot(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    files = []
    for policy in ("abbra-fleet", "nearest"):
        for reading in ("offline", "online"):
            out = tmp_path / f"{policy}-{reading}.json"
            assert main(["bench", "fleet", str(C101), "--policy", policy, "--reading",
                         reading, "--quiet", "--out", str(out)]) == 0  # fmt: skip
            files.append(str(out))
    capsys.readouterr()
    png = tmp_path / "fleet.png"
    assert main(["bench", "report", *files, "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "**offline**" in text and "**online**" in text
    assert text.count("| 25 | abbra-fleet |") == 2 and text.count("| 25 | nearest |") == 2
    assert png.stat().st_size > 10_000


def test_a_waiting_task_is_served_when_a_robot_comes_free() -> None:
    from app.bench.fleet_policies import NearestPolicy
    from app.bench.fleet_sim import simulate
    from app.bench.vrptw import VrptwInstance

    # one robot, two tasks at 0 with loose deadlines: the second waits for the robot
    inst = VrptwInstance(
        name="T.2.1", robots=1, depot=(0.0, 0.0), points=((3.0, 4.0), (6.0, 8.0)),
        ready=(0.0, 0.0), due=(100.0, 100.0), service=(1.0, 1.0), horizon=1000.0, scale=1.0,
    )  # fmt: skip
    r = simulate(inst, NearestPolicy(), "offline")
    assert (r.served, r.missed) == (2, 0) and r.travel == 20.0
