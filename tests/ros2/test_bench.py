"""``abbra bench ros2`` runs the three processes and reports every figure (not their values)."""

from __future__ import annotations

import pytest

from app.robot.ros2.bench import run
from app.robot.ros2.convert import summary_ms
from tests.ros2.conftest import _IDS

pytestmark = pytest.mark.slow


def test_summaries_are_nearest_rank_percentiles_in_milliseconds() -> None:
    values = [i / 1000.0 for i in range(1, 101)]  # 1..100 ms
    assert summary_ms(values) == {"p50": 51.0, "p99": 99.0, "max": 100.0, "n": 100}
    assert summary_ms([]) is None


def test_the_bench_measures_commands_and_latencies_from_a_short_run() -> None:
    out = run(seconds=3.0, rate_hz=20.0, domain_id=1 + next(_IDS) % 231)
    assert out["gotos"] >= 1 and out["cmd_vel_messages"] > 20
    for key in ("command_period_ms", "cmd_vel_one_way_ms", "odom_one_way_ms"):
        assert out[key]["n"] > 20, key
        assert 0 <= out[key]["p50"] <= out[key]["p99"] <= out[key]["max"], key
    assert out["odom_to_command_ms"]["n"] > 20
    assert out["driver_faults"] == 0
