"""The protocol's messages: versioned, additive, and strict about what they must carry."""

from __future__ import annotations

from datetime import UTC, datetime

import pytest
from pydantic import ValidationError

from app.fleet import subjects
from app.fleet.schemas import BidReply, Heartbeat, Order, Point, TaskEvent, TaskOrder, decode

NOW = datetime(2026, 1, 1, tzinfo=UTC)


def test_an_order_round_trips_through_json_with_version_1() -> None:
    task = TaskOrder(id="t1", kind="goto", label="a", target=Point(x=1, y=2), deadline_at=NOW)
    order = Order(op="assign", task_id="t1", attempt=2, task=task, issued_at=NOW)
    back = decode(Order, order.encode())
    assert back == order
    assert back.v == 1
    assert back.task is not None and back.task.target == Point(x=1.0, y=2.0)


def test_a_reader_ignores_fields_a_newer_writer_added() -> None:
    raw = BidReply(round="r", robot_id="a", ok=True).model_dump(mode="json")
    raw["carbon_g"] = 12.5
    import json

    assert decode(BidReply, json.dumps(raw).encode()).robot_id == "a"


def test_another_protocol_version_is_refused() -> None:
    raw = b'{"v": 2, "round": "r", "robot_id": "a", "ok": true}'
    with pytest.raises(ValidationError):
        decode(BidReply, raw)


def test_a_heartbeat_without_a_pose_is_refused() -> None:
    with pytest.raises(ValidationError, match="pose"):
        decode(
            Heartbeat,
            b'{"robot_id": "a", "boot": "b", "seq": 1, "sent_at": "2026-01-01T00:00:00Z", '
            b'"mode": "running", "velocity": {"linear": 0, "angular": 0}}',
        )


def test_event_message_ids_name_robot_task_attempt_and_seq() -> None:
    ev = TaskEvent(
        robot_id="r1", task_id="t", attempt=3, seq=4, kind="active", status="active", at=NOW
    )
    assert ev.msg_id == "r1:t:3:4"


@pytest.mark.parametrize("bad", ["", "a.b", "a b", "x*", "r>", "é", "a" * 65])
def test_robot_ids_must_be_one_nats_token(bad: str) -> None:
    with pytest.raises(ValueError, match="robot-id"):
        subjects.check_robot_id(bad)


def test_per_robot_subjects_carry_the_robot_id_last() -> None:
    assert subjects.orders("r-1") == "abbra.v1.cmd.r-1"
    assert subjects.robot_of(subjects.heartbeat("r_2")) == "r_2"
    assert subjects.events("x").startswith(subjects.EVT_SUBJECTS[:-1])
