"""The driver's reading of the latest status frames, by value (no link)."""

from __future__ import annotations

from app.robot.rmp import codec, report
from app.robot.rmp.constants import STATUS1_MOTORS_ENABLED, OperationalMode


def test_motors_disabled_is_a_fault_only_when_configured() -> None:
    status = {codec.CuStatus: codec.CuStatus(controller_mode=0, word1=0, word2=0)}
    assert report.faults(status, stop_on_motors_disabled=True) == ("motors_disabled",)
    assert report.faults(status, stop_on_motors_disabled=False) == ()


def test_a_disabled_mode_is_a_fault_and_healthy_status_is_none() -> None:
    power = codec.PowerStatus(OperationalMode.DISABLED, 0, 12.0, 70.0)
    cu = codec.CuStatus(controller_mode=0, word1=STATUS1_MOTORS_ENABLED, word2=0)
    assert report.faults({codec.PowerStatus: power}, True) == ("operational_mode_disabled",)
    assert report.faults({codec.CuStatus: cu}, True) == ()


def test_summary_names_what_arrived_and_the_age() -> None:
    power = codec.PowerStatus(OperationalMode.TRACTOR, 1, 12.3456, 70.126)
    out = report.summary({codec.PowerStatus: power}, status_age_s=-0.5)
    assert out == {
        "operational_mode": "tractor",
        "gain_schedule": 1,
        "ui_battery_v": 12.346,
        "base_battery_v": 70.13,
        "status_age_s": 0.0,
    }
    assert report.summary({}, None) == {}
