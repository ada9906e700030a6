"""``abbra bench navigation``: its layouts and its report (the 300-layout run is by hand)."""

from __future__ import annotations

from app.bench.navigation import BUDGET_S, bench, layout, render


def test_a_layout_is_the_same_for_its_number_and_counts_only_when_reachable() -> None:
    counted = [case for n in range(100, 112) if (case := layout(n)) is not None]
    assert counted, "no layout of twelve counted"
    again = layout(counted[0].number)
    assert again is not None and again.scenario == counted[0].scenario
    for case in counted:
        assert case.path_m >= 1.0 and case.scenario.duration_s == BUDGET_S
        assert not case.scenario.map_known
    known = layout(counted[0].number, map_known=True)
    assert known is not None and known.scenario.map_known


def test_the_report_counts_every_layout_once_and_names_the_ones_that_did_not_arrive() -> None:
    result = bench(first=100, layouts=3, map_known=True)
    assert result["arrived"] == 3 and result["failed"] == [], result  # with the map: planned
    assert result["time_ratio_median"] <= result["time_ratio_max"]
    text = render({**result, "failed": [{"layout": 7, "status": "active", "path_m": 4.2}]})
    assert "of 3 gotos arrived" in text and "not arrived: layout 7 (active, path 4.2 m)" in text
