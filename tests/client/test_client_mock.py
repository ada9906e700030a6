"""The client against a scripted transport: requests it builds, answers it decodes, errors."""

from __future__ import annotations

import json
from collections.abc import Callable

import httpx
import pytest

from app.client import AbbraClient, ApiError, AsyncAbbraClient, ServerUnreachable, task_body

Seen = list[httpx.Request]


def _scripted(
    answer: Callable[[httpx.Request], httpx.Response],
) -> tuple[httpx.MockTransport, Seen]:
    seen: Seen = []

    def handle(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return answer(request)

    return httpx.MockTransport(handle), seen


TASK = {"id": "t1", "kind": "goto", "status": "queued", "estimate": {"time_left_s": 5.0}}


def test_create_task_posts_the_design_body_with_token_and_idempotency_key() -> None:
    transport, seen = _scripted(lambda r: httpx.Response(201, json=TASK))
    with AbbraClient("http://robot:8000/", token="s3cret", transport=transport) as client:
        task = client.create_task(
            "goto", target=(3, 4), deadline_s=120, label="kitchen", idempotency_key="k-1"
        )
    assert task == TASK
    request = seen[0]
    assert (request.method, str(request.url)) == ("POST", "http://robot:8000/api/v1/tasks")
    assert json.loads(request.content) == {
        "kind": "goto",
        "target": {"x": 3.0, "y": 4.0},
        "deadline_s": 120.0,
        "label": "kitchen",
    }
    assert request.headers["Authorization"] == "Bearer s3cret"
    assert request.headers["Idempotency-Key"] == "k-1"


def test_no_token_sends_no_authorization_header() -> None:
    transport, seen = _scripted(lambda r: httpx.Response(200, json={"status": "ok"}))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert client.health() == {"status": "ok"}
    assert "Authorization" not in seen[0].headers
    assert seen[0].url.path == "/healthz"


@pytest.mark.parametrize(
    ("call", "method", "path"),
    [
        (lambda c: c.get_task("a/b"), "GET", "/api/v1/tasks/a%2Fb"),
        (lambda c: c.cancel_task("t1"), "DELETE", "/api/v1/tasks/t1"),
        (lambda c: c.robot(), "GET", "/api/v1/robot"),
        (lambda c: c.estop(), "POST", "/api/v1/robot/estop"),
        (lambda c: c.release(), "POST", "/api/v1/robot/release"),
        (lambda c: c.auctions(), "GET", "/api/v1/auctions/latest"),
        (lambda c: c.map(), "GET", "/api/v1/map"),
        (lambda c: c.time(), "GET", "/api/v1/time"),
        (lambda c: c.estop(robot="r/2"), "POST", "/api/v1/robots/r%2F2/estop"),
        (lambda c: c.release(robot="r1"), "POST", "/api/v1/robots/r1/release"),
        (lambda c: c.robots(), "GET", "/api/v1/robots"),
    ],
)
def test_each_verb_goes_to_its_design_path(
    call: Callable[[AbbraClient], object], method: str, path: str
) -> None:
    transport, seen = _scripted(lambda r: httpx.Response(200, json={"ok": True}))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert call(client) == {"ok": True}
    assert seen[0].method == method
    assert seen[0].url.raw_path.decode() == path


@pytest.mark.parametrize(
    "answer", [[TASK], {"tasks": [TASK], "total": 1}, {"items": [TASK], "next": None}]
)
def test_list_tasks_accepts_a_bare_or_wrapped_list_and_sends_the_filter(answer: object) -> None:
    transport, seen = _scripted(lambda r: httpx.Response(200, json=answer))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert client.list_tasks("active", limit=5) == [TASK]
    assert dict(seen[0].url.params) == {"status": "active", "limit": "5"}


def test_a_batch_is_posted_as_one_array_and_answers_the_created_tasks() -> None:
    transport, seen = _scripted(lambda r: httpx.Response(201, json=[TASK, TASK]))
    bodies = [{"kind": "goto", "target": {"x": 1, "y": 2}}, {"kind": "find", "object": "green"}]
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert client.submit_batch(bodies) == [TASK, TASK]
    assert seen[0].url.raw_path.decode() == "/api/v1/tasks:batch"
    assert json.loads(seen[0].content) == bodies


def test_auction_history_sends_since_and_resource() -> None:
    changes = [{"t": 1.5, "resource": "drive", "task": "t1", "behavior": "goto:t1"}]
    transport, seen = _scripted(lambda r: httpx.Response(200, json=changes))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert client.auction_history(since=1.0, resource="drive") == changes
    assert seen[0].url.path == "/api/v1/auctions"
    assert dict(seen[0].url.params) == {"since": "1.0", "resource": "drive"}


def test_a_pinned_task_carries_its_robot() -> None:
    transport, seen = _scripted(lambda r: httpx.Response(201, json=TASK))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        client.create_task("find", object="green", robot="r2")
    assert json.loads(seen[0].content) == {"kind": "find", "object": "green", "robot": "r2"}


def test_task_events_returns_the_list_of_events() -> None:
    events = [{"seq": 1, "kind": "created"}, {"seq": 2, "kind": "started"}]
    transport, _ = _scripted(lambda r: httpx.Response(200, json={"events": events}))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert client.task_events("t1") == events


def test_metrics_text_is_returned_as_text() -> None:
    text = "# HELP abbra_cycles_total x\nabbra_cycles_total 12\n"
    transport, _ = _scripted(lambda r: httpx.Response(200, text=text))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        assert client.metrics_text() == text


def test_validation_error_carries_status_field_and_message() -> None:
    detail = [{"loc": ["body", "target", "x"], "msg": "Input should be finite", "type": "x"}]
    transport, _ = _scripted(lambda r: httpx.Response(422, json={"detail": detail}))
    with (
        AbbraClient("http://robot:8000", transport=transport) as client,
        pytest.raises(ApiError) as caught,
    ):
        client.submit({"kind": "goto", "target": {"x": "far", "y": 0}})
    err = caught.value
    assert (err.status, err.field, err.is_validation) == (422, "target.x", True)
    assert err.message == "target.x: Input should be finite"
    assert str(err) == "HTTP 422 on POST /api/v1/tasks: target.x: Input should be finite"


def test_not_found_and_rate_limit_errors_keep_the_server_message() -> None:
    def answer(request: httpx.Request) -> httpx.Response:
        if request.method == "GET":
            return httpx.Response(404, json={"detail": "task nope not found"})
        return httpx.Response(
            429, json={"detail": "too many requests"}, headers={"Retry-After": "2"}
        )

    transport, _ = _scripted(answer)
    with AbbraClient("http://robot:8000", transport=transport) as client:
        with pytest.raises(ApiError) as missing:
            client.get_task("nope")
        with pytest.raises(ApiError) as limited:
            client.create_task("find", object="green")
    assert (missing.value.status, missing.value.message) == (404, "task nope not found")
    assert not missing.value.is_validation
    assert (limited.value.status, limited.value.retry_after_s) == (429, 2.0)


def test_a_plain_text_error_body_is_shown_as_it_came() -> None:
    transport, _ = _scripted(lambda r: httpx.Response(502, text="bad gateway"))
    with (
        AbbraClient("http://robot:8000", transport=transport) as client,
        pytest.raises(ApiError) as caught,
    ):
        client.robot()
    assert (caught.value.status, caught.value.message) == (502, "bad gateway")


def test_a_refused_connection_is_server_unreachable() -> None:
    def refuse(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("connection refused", request=request)

    transport, _ = _scripted(refuse)
    with (
        AbbraClient("http://robot:8000", transport=transport) as client,
        pytest.raises(ServerUnreachable) as caught,
    ):
        client.health()
    assert "http://robot:8000" in str(caught.value)


def test_bad_task_input_is_rejected_locally_naming_the_field() -> None:
    transport, seen = _scripted(lambda r: httpx.Response(201, json=TASK))
    with AbbraClient("http://robot:8000", transport=transport) as client:
        with pytest.raises(ValueError, match=r"^target: kind 'goto' needs a target"):
            client.create_task("goto")
        with pytest.raises(ValueError, match=r"^target\.y: must be a finite number"):
            client.create_task("drop", target=(1.0, float("nan")))
    assert seen == []


async def test_async_client_makes_the_same_calls_and_raises_the_same_errors() -> None:
    def answer(request: httpx.Request) -> httpx.Response:
        if request.url.path.endswith("/tasks") and request.method == "POST":
            return httpx.Response(201, json=TASK)
        return httpx.Response(401, json={"detail": "missing or bad bearer token"})

    seen: Seen = []

    async def handle(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return answer(request)

    transport = httpx.MockTransport(handle)
    async with AsyncAbbraClient("http://robot:8000", token="t", transport=transport) as client:
        assert await client.create_task("pick", object="ball") == TASK
        with pytest.raises(ApiError) as caught:
            await client.estop()
    assert json.loads(seen[0].content) == {"kind": "pick", "object": "ball"}
    assert (caught.value.status, caught.value.message) == (401, "missing or bad bearer token")
    assert seen[1].headers["Authorization"] == "Bearer t"


async def test_both_clients_page_through_all_tasks_with_the_same_requests() -> None:
    def answer(request: httpx.Request) -> httpx.Response:
        offset = int(request.url.params["offset"])
        return httpx.Response(
            200, json=[{"id": f"t{offset + i}"} for i in range(min(2, 5 - offset))]
        )

    sync_transport, sync_seen = _scripted(answer)
    with AbbraClient("http://robot:8000", transport=sync_transport) as client:
        tasks = client.all_tasks("queued", page_size=2)
    async_transport, async_seen = _scripted(answer)
    async with AsyncAbbraClient("http://robot:8000", transport=async_transport) as aclient:
        assert await aclient.all_tasks("queued", page_size=2) == tasks
    assert [t["id"] for t in tasks] == ["t0", "t1", "t2", "t3", "t4"]
    assert [str(r.url) for r in sync_seen] == [str(r.url) for r in async_seen]
    assert len(sync_seen) == 3


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "fly"}, "kind: must be one of"),
        ({"kind": "find"}, "object: kind 'find' needs an object name"),
        ({"kind": "find", "object": " "}, "object: must be a non-empty name"),
        ({"kind": "goto", "target": (1, 2), "deadline_s": 0}, "deadline_s: must be positive"),
        ({"kind": "goto", "target": {"x": 1}}, "target: needs exactly x and y"),
        (
            {"kind": "goto", "target": (1, 2), "deadline_s": 5, "deadline_at": "2030-01-01T00:00"},
            "deadline_s: give deadline_s or deadline_at, not both",
        ),
        ({"kind": "goto", "target": (1, 2), "deadline_at": "soon"}, "deadline_at: not an ISO"),
        ({"kind": "goto", "target": (1, 2), "constraint": "preferred"}, "constraint: 'preferred'"),
        ({"kind": "goto", "target": (1, 2), "constraint": "maybe"}, "constraint: must be"),
        ({"kind": "goto", "target": (True, 2)}, "target.x: must be a number"),
    ],
)
def test_task_body_names_the_bad_field(kwargs: dict[str, object], message: str) -> None:
    kind = str(kwargs.pop("kind"))
    with pytest.raises(ValueError, match=f"^{message}"):
        task_body(kind, **kwargs)  # type: ignore[arg-type]


def test_task_body_takes_a_naive_deadline_at_as_utc() -> None:
    body = task_body(
        "visit", object="red", deadline_at="2030-01-01T12:00:00", constraint="preferred"
    )
    assert body == {
        "kind": "visit",
        "object": "red",
        "deadline_at": "2030-01-01T12:00:00+00:00",
        "constraint": "preferred",
    }


def test_a_model_level_validation_error_is_attributed_to_the_field_it_names() -> None:
    detail = [
        {"loc": ["body"], "msg": "Value error, target: kind 'goto' needs a target", "type": "v"}
    ]
    transport, _ = _scripted(lambda r: httpx.Response(422, json={"detail": detail}))
    with (
        AbbraClient("http://robot:8000", transport=transport) as client,
        pytest.raises(ApiError) as caught,
    ):
        client.submit({"kind": "goto"})
    assert (caught.value.field, caught.value.message) == (
        "target",
        "target: kind 'goto' needs a target",
    )
