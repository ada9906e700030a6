"""The client against a real server over loopback: every verb, the error paths, the stream."""

from __future__ import annotations

import time

import pytest

from app.client import AbbraClient, ApiError, AsyncAbbraClient
from tests.client.conftest import Live

TIMEOUT_S = 30.0
FINAL = {"completed", "missed", "cancelled", "failed"}


def test_every_read_verb_answers_with_the_design_shapes(live: Live) -> None:
    with AbbraClient(live.url) as client:
        assert client.health()
        assert {"t", "now", "speed"} <= set(client.time())
        world = client.map()
        assert world["size"] == [20.0, 15.0] and world["walls"]
        robot = client.robot()
        assert {"pose", "velocity", "mode", "resources", "driver"} <= set(robot)
        assert robot["mode"] == "running"
        assert isinstance(client.auctions(), dict)
        assert "abbra_cycle_seconds_bucket" in client.metrics_text()


def test_a_task_is_created_listed_logged_and_cancelled(live: Live) -> None:
    with AbbraClient(live.url) as client:
        client.estop()  # the robot stays put: the task cannot finish before it is cancelled
        task = client.create_task(
            "goto", target=(12.0, 3.0), deadline_s=600, label="far", requester="tests"
        )
        assert task["status"] in ("queued", "active") and task["label"] == "far"
        assert task["estimate"]["feasible"] is True and task["estimate"]["time_left_s"] > 0
        assert client.get_task(task["id"])["id"] == task["id"]
        assert task["id"] in [t["id"] for t in client.list_tasks()]
        assert task["id"] in [t["id"] for t in client.all_tasks(page_size=1)]
        cancelled = client.cancel_task(task["id"])
        assert cancelled["status"] == "cancelled"
        events = client.task_events(task["id"])
        assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
        assert client.task_events(task["id"], after=events[-1]["seq"]) == []
        assert task["id"] in [t["id"] for t in client.list_tasks("cancelled")]


def test_a_retried_post_with_the_same_idempotency_key_returns_the_same_task(live: Live) -> None:
    with AbbraClient(live.url) as client:
        first = client.create_task("find", object="green-cup", idempotency_key="once")
        again = client.create_task("find", object="green-cup", idempotency_key="once")
        assert again["id"] == first["id"]
        with pytest.raises(ApiError) as caught:
            client.create_task("find", object="red-ball", idempotency_key="once")
        assert caught.value.status == 409


@pytest.mark.parametrize(
    ("body", "status", "field"),
    [
        ({"kind": "goto", "target": {"x": 8.0, "y": 3.0}}, 422, "target"),  # inside a wall
        ({"kind": "goto", "target": {"x": 25.0, "y": 3.0}}, 422, "target"),  # off the map
        ({"kind": "goto", "target": {"x": "far", "y": 3.0}}, 422, "target.x"),
        ({"kind": "visit", "object": "unicorn"}, 422, "object"),
        ({"kind": "fly", "target": {"x": 1, "y": 1}}, 422, "kind"),
        ({"kind": "find", "object": "green-cup", "deadline_at": "2000-01-01T00:00:00Z"}, 422, None),
    ],
)
def test_bad_input_is_an_api_error_naming_the_field(
    live: Live, body: dict[str, object], status: int, field: str | None
) -> None:
    with AbbraClient(live.url) as client, pytest.raises(ApiError) as caught:
        client.submit(body)
    err = caught.value
    assert err.status == status and err.is_validation
    if field is not None:
        assert err.field == field
    assert err.message and str(status) in str(err)


def test_an_unknown_task_is_404_naming_the_id(live: Live) -> None:
    with AbbraClient(live.url) as client, pytest.raises(ApiError) as caught:
        client.get_task("no-such-task")
    assert (caught.value.status, caught.value.field) == (404, "id")
    assert "no-such-task" in caught.value.message


def test_estop_holds_the_robot_until_release(live: Live) -> None:
    with AbbraClient(live.url) as client:
        client.estop()
        assert client.robot()["mode"] == "estopped"
        client.release()
        assert client.robot()["mode"] == "running"


def test_with_a_token_mutations_and_the_stream_need_it(guarded: Live) -> None:
    with AbbraClient(guarded.url) as anonymous:
        assert anonymous.health()
        with pytest.raises(ApiError) as caught:
            anonymous.create_task("find", object="green-cup")
        assert caught.value.status == 401
        with pytest.raises(ApiError) as refused, anonymous.stream():
            pass
        assert refused.value.status in (401, 403)
    with AbbraClient(guarded.url, token="s3cret") as client:
        assert client.create_task("find", object="green-cup")["status"] in ("queued", "active")
        with client.stream() as stream:
            first = stream.recv(timeout_s=TIMEOUT_S)
        assert first is not None and first["type"] == "snapshot"


def test_the_sync_stream_starts_with_a_snapshot_then_filters_by_type(live: Live) -> None:
    with AbbraClient(live.url) as client, client.stream(types={"metrics"}) as stream:
        message = stream.recv(timeout_s=TIMEOUT_S)
    assert message is not None and message["type"] == "metrics"
    assert {"cycle_ms_p50", "cycle_ms_p99", "jitter_ms_p99", "cycles"} <= set(message)


async def test_the_async_stream_follows_three_tasks_to_completion(live: Live) -> None:
    targets = [(4.0, 2.0), (4.0, 4.0), (2.5, 5.0)]
    async with AsyncAbbraClient(live.url) as client:
        async with client.stream() as stream:
            first = await stream.recv(timeout_s=TIMEOUT_S)
            assert first is not None and first["type"] == "snapshot"
            ids = []
            for k, target in enumerate(targets):
                task = await client.create_task("goto", target=target, deadline_s=300, label=f"{k}")
                ids.append(task["id"])
            finished: dict[str, str] = {}
            while len(finished) < len(ids):
                message = await stream.recv(timeout_s=TIMEOUT_S)
                assert message is not None, "the stream closed"
                if message["type"] != "task":
                    continue
                task = message["task"]
                if task["id"] in ids and task["status"] in FINAL:
                    finished[task["id"]] = task["status"]
        assert finished == dict.fromkeys(ids, "completed")
        done = [await client.get_task(i) for i in ids]
    assert all(t["completed_at"] for t in done)


async def test_wait_for_returns_tasks_that_ended_before_and_after_it_was_called(
    live: Live,
) -> None:
    async with AsyncAbbraClient(live.url) as client:
        early = await client.create_task("goto", target=(2.5, 2.0), label="early")
        await client.wait_for([early["id"]], timeout_s=TIMEOUT_S)
        late = await client.create_task("goto", target=(3.0, 4.0), label="late")
        done = await client.wait_for([early["id"], late["id"]], timeout_s=TIMEOUT_S)
    assert {k: v["status"] for k, v in done.items()} == {
        early["id"]: "completed",
        late["id"]: "completed",
    }


def test_sync_wait_for_times_out_on_a_task_that_cannot_move(live: Live) -> None:
    with AbbraClient(live.url) as client:
        client.estop()
        task = client.create_task("goto", target=(12.0, 3.0))
        with pytest.raises(TimeoutError, match=task["id"]):
            client.wait_for([task["id"]], timeout_s=0.5)


def test_a_filtered_recv_honours_its_timeout_while_other_types_keep_arriving(live: Live) -> None:
    with AbbraClient(live.url) as client, client.stream(types={"task"}) as stream:
        started = time.monotonic()
        with pytest.raises(TimeoutError):
            stream.recv(timeout_s=0.3)  # robot and metrics frames arrive; no task frames do
        # Generous bound: the bug this guards against (the timeout restarting on every
        # unwanted frame) never times out at all while the robot publishes at 20 Hz.
        assert time.monotonic() - started < 10.0
