"""The paper's fourteen experiments reproduce through the auction alone (paper section 4).

Every bundled ``paper-*`` scenario is run headless with its seed; the completion order must be
the paper's, and the drive may change hands only a bounded number of times, without
flip-flopping between two behaviors.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from app.scenarios.loader import bundled_names
from app.scenarios.runner import RunResult

PAPER = {
    "paper-1.1": ["blue", "red"],
    "paper-1.2": ["red", "blue"],
    "paper-1.3": ["green", "blue", "red"],
    "paper-2.1": ["4", "2", "green", "1", "3", "5"],
    "paper-2.2": ["5", "1", "green", "2", "4", "3"],
    "paper-2.3": ["3", "green", "5", "4", "2", "1"],
    "paper-2.4": ["4", "2", "green", "1", "3", "5"],
    "paper-2.5": ["4", "2", "5", "3", "1", "green"],
    "paper-2.6": ["4", "2", "green", "1", "3", "5"],
    "paper-3.1": ["1", "green", "2", "3"],
    "paper-3.2": ["1", "green", "3"],
    "paper-3.3": ["2", "3", "green", "1"],
    "paper-3.4": ["green", "2", "3", "1"],
    "paper-3.5": ["green", "1", "2", "3"],
}

Run = Callable[[str], RunResult]


def test_all_fourteen_experiments_are_bundled() -> None:
    assert set(PAPER) <= set(bundled_names())


@pytest.mark.parametrize("name", sorted(PAPER))
def test_completion_order_is_the_papers(name: str, paper_run: Run) -> None:
    result = paper_run(name)
    assert result.order == PAPER[name]
    expected_missed = ["2"] if name == "paper-3.2" else []
    assert result.missed == expected_missed
    assert result.scenario.expect_order == tuple(PAPER[name])
    assert result.matches_expect()


@pytest.mark.parametrize("name", sorted(PAPER))
def test_drive_changes_hands_a_bounded_number_of_times(name: str, paper_run: Run) -> None:
    result = paper_run(name)
    drive = [(e["t"], e["task"]) for e in result.timeline if e["resource"] == "drive"]
    done_at = {t.label: t.finished_t for t in result.tasks}
    # one hand-over per task, a few interruptions (opportunism, new requests), the final release
    assert result.switches()["drive"] <= 2 * len(result.tasks) + 1
    # no flip-flop: the drive may come back to a task it left once B is done (an opportunity
    # taken, a deadline served), but never bounces A -> B -> A while B is still unfinished
    bounces = []
    for (_, a), (_, b), (t2, c) in zip(drive, drive[1:], drive[2:], strict=False):
        b_done = b is not None and done_at.get(b) is not None and done_at[b] <= t2 + 1e-9
        if a == c and a != b and not b_done:
            bounces.append((a, b, t2))
    assert bounces == []


def test_phase_one_and_two_reason_in_euclid_and_phase_three_on_the_map(paper_run: Run) -> None:
    for name in PAPER:
        s = paper_run(name).scenario
        phase = name.split("-")[1][0]
        assert s.map_known is (phase == "3")
        assert s.late_policy == ("drop" if phase == "3" else "escalate")


def test_goal_three_completes_by_passing_while_the_robot_wanders(paper_run: Run) -> None:
    result = paper_run("paper-2.3")
    wins = [e for e in result.timeline if e["resource"] == "drive" and e["task"] == "3"]
    first_find = next(e["t"] for e in result.timeline if e["task"] == "green")
    three = next(t for t in result.tasks if t.label == "3")
    assert three.completed_t is not None
    # goal 3 only ever held the drive before the find's deadline term took over
    assert all(e["t"] <= first_find for e in wins)
    held_by_find = [
        e for e in result.timeline if e["resource"] == "drive" and e["t"] <= three.completed_t
    ]
    assert held_by_find[-1]["task"] == "green"


def test_infeasible_critical_deadline_is_dropped_at_once(paper_run: Run) -> None:
    result = paper_run("paper-3.2")
    two = next(t for t in result.tasks if t.label == "2")
    assert two.status == "missed"
    assert two.finished_t == pytest.approx(two.requested_t)
    assert two.late
    assert not any(e["task"] == "2" for e in result.timeline)


def test_tight_feasible_deadline_beats_the_nearer_goal_and_is_met(paper_run: Run) -> None:
    result = paper_run("paper-3.3")
    two = next(t for t in result.tasks if t.label == "2")
    assert result.order[0] == "2"
    assert two.completed_t is not None and two.deadline_t is not None
    assert two.completed_t <= two.deadline_t
    assert not two.late


def test_a_task_requested_at_run_time_bids_on_the_next_cycle(paper_run: Run) -> None:
    for name, label in (("paper-2.5", "5"), ("paper-2.4", "green"), ("paper-3.5", "1")):
        result = paper_run(name)
        rec = next(t for t in result.tasks if t.label == label)
        assert rec.requested_t is not None
        trigger = result.scenario.tasks[[t.label for t in result.scenario.tasks].index(label)]
        if trigger.after is not None:
            before = next(t for t in result.tasks if t.label == trigger.after)
            assert rec.requested_t == pytest.approx(before.completed_t)
        else:
            assert rec.requested_t == pytest.approx(trigger.at_s)
        dt = result.scenario.control_period_s
        # requested during one cycle, it bids in the next one (paper eq. 2)
        assert rec.first_bid_t is not None
        assert rec.requested_t < rec.first_bid_t + 1e-9 <= rec.requested_t + dt + 1e-6
        # critical deadline: it takes the drive within a few cycles of joining
        won = next(e["t"] for e in result.timeline if e["task"] == label)
        assert won <= rec.requested_t + 6 * dt


def test_camera_and_base_are_held_by_different_behaviors_at_once_during_find(
    paper_run: Run,
) -> None:
    result = paper_run("paper-1.3")
    holders: dict[str, tuple[str | None, str | None]] = {}
    both_by_find = other_drives_while_scanning = False
    for e in result.timeline:
        holders[e["resource"]] = (e["task"], e["behavior_id"])
        cam, drive = holders.get("camera"), holders.get("drive")
        if cam is None or drive is None or cam[0] != "green":
            continue
        if drive[0] == "green":
            assert drive[1] != cam[1]
            both_by_find = True
        elif drive[0] is not None:
            other_drives_while_scanning = True
    assert both_by_find and other_drives_while_scanning
