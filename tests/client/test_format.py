"""What people read: task lines, the task table and stream message lines."""

from __future__ import annotations

from app.client.format import message_line, task_line, task_table

TASK = {
    "id": "t7",
    "kind": "goto",
    "label": "kitchen",
    "status": "active",
    "deadline_at": "2026-12-14T17:03:12.5+00:00",
    "constraint": "critical",
    "estimate": {"time_left_s": 12.34, "feasible": True},
    "late": False,
    "target": {"x": 3, "y": 4},
}


def test_a_task_line_shows_where_when_and_whether_it_fits() -> None:
    assert task_line(TASK) == (
        "t7  goto   active     kitchen at (3.00, 4.00)  due 17:03:12 (critical)"
        "  est ~12.3 s feasible"
    )


def test_an_infeasible_late_failed_task_says_so() -> None:
    task = TASK | {
        "estimate": {"time_left_s": 90, "feasible": False},
        "late": True,
        "error": "boom",
        "status": "failed",
    }
    line = task_line(task)
    assert "NOT feasible" in line and "LATE" in line and line.endswith("error: boom")


def test_a_task_with_missing_fields_still_renders() -> None:
    assert task_line({"id": "x"}) == "x  -      -          -  est unknown"


def test_a_task_whose_place_is_unknown_has_no_made_up_estimate() -> None:
    task = {"id": "f1", "kind": "find", "status": "queued", "object": "green-cup"}
    line = task_line(task | {"estimate": {"time_left_s": None, "feasible": None}})
    assert line.endswith("est unknown")


def test_the_task_table_aligns_columns_under_a_header() -> None:
    other = {"id": "t10", "kind": "find", "status": "queued", "object": "green"}
    lines = task_table([TASK, other]).splitlines()
    assert lines[0].split() == ["ID", "KIND", "STATUS", "LABEL", "DEADLINE", "ESTIMATE", "LATE"]
    assert lines[1].index("goto") == lines[2].index("find") == lines[0].index("KIND")
    assert task_table([]) == "no tasks"


def test_stream_messages_render_as_one_line_each() -> None:
    auction = {
        "type": "auction",
        "t": 1.5,
        "auctions": {
            "drive": {"winner": "goto:t7", "winner_label": "kitchen", "bids": [{}, {}]},
            "camera": {"winner": None, "bids": []},
        },
    }
    assert message_line(auction) == (
        "t=    1.50 auction  camera: none (0 bids); drive: goto:t7 [kitchen] (2 bids)"
    )
    metrics = {
        "type": "metrics",
        "t": 2,
        "cycle_ms_p50": 0.4,
        "cycle_ms_p99": 1.25,
        "jitter_ms_p99": 0.8,
        "overruns": 0,
        "cycles": 40,
    }
    assert message_line(metrics).endswith(
        "cycle p50 0.40 ms, p99 1.25 ms, jitter p99 0.80 ms, overruns 0, cycles 40"
    )
    task = {"type": "task", "t": 3, "event": {"kind": "completed"}, "task": TASK}
    assert message_line(task).startswith("t=    3.00 task     completed: t7  goto")
    robot = {
        "type": "robot",
        "t": 4,
        "mode": "running",
        "pose": {"x": 1, "y": 2, "heading": 0.5},
        "velocity": {"linear": 0.3},
        "resources": {"drive": {"task": "t7", "behavior": "goto:t7"}, "camera": None},
    }
    assert message_line(robot).endswith(
        "running pose=(1.00, 2.00, 0.50) v=0.30 m/s camera=- drive=goto:t7"
    )
    assert message_line({"type": "hello", "n": 1}) == 't=       - hello    {"n":1}'


def test_a_task_whose_place_is_unknown_says_so() -> None:
    task = {"id": "f1", "kind": "find", "status": "queued", "object": "green"}
    line = task_line({**task, "estimate": {"time_left_s": None, "feasible": None}})
    assert line.endswith("est unknown")
