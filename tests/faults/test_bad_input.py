"""Bad input against a real server (issue 16): each case the outside probe found answers a
4xx with a JSON body naming the problem, and nothing it does creates a task, moves the robot
or stops the loop."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.faults.conftest import Server, raw_request, start, status_of

GOOD = b'{"kind": "goto", "target": {"x": 3, "y": 4}}'


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    started: list[Server] = []
    db: Path = tmp_path_factory.mktemp("bad") / "abbra.db"
    yield start(started, db, "--rate-limit", "100000")
    for s in started:
        s.proc.kill()
        s.proc.wait(timeout=30)


def post_raw(server: Server, body: bytes, headers: dict[str, str] | None = None) -> httpx.Response:
    h = {"content-type": "application/json", **(headers or {})}
    return httpx.post(f"{server.url}/api/v1/tasks", content=body, headers=h, timeout=30)


def assert_names(r: httpx.Response, status: int, *words: str) -> None:
    assert r.status_code == status, (r.status_code, r.text)
    assert r.headers["content-type"].startswith("application/json"), r.headers
    body = r.json()
    assert "detail" in body, body
    for word in words:
        assert word in r.text, (word, r.text)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (b'{"kind": "goto", "target": {"x": 1e308, "y": 4}}', "target"),
        (b'{"kind": "goto", "target": {"x": 3, "y": -1e308}}', "target"),
        (b'{"kind": "drop", "target": {"x": 1e308, "y": 1e308}}', "target"),
        (b'{"kind": "goto", "target": {"x": true, "y": 4}}', "x"),
        (b'{"kind": "goto", "target": {"x": "3", "y": 4}}', "x"),
        (b'{"kind": "goto", "target": {"x": 3, "y": 4}, "deadline_s": true}', "deadline_s"),
        (b'{"kind": "goto", "target": {"x": 3, "y": 4}, "deadline_s": "60"}', "deadline_s"),
        (
            b'{"kind": "goto", "target": {"x": 3, "y": 4},'
            b' "deadline_at": "9999-12-31T23:59:59.999999-14:00"}',
            "deadline_at",
        ),
        (
            b'{"kind": "goto", "target": {"x": 3, "y": 4}, "deadline_at": "0001-01-01T00:00:00Z"}',
            "deadline_at",
        ),
        (b'{"kind": "goto", "target": {"x": 3, "y": 4}, "label": "\\ud800"}', "label"),
        (b'{"kind": "find", "object": "\\udfff"}', "object"),
        (b'{"kind": "goto", "target": {"x": 3, "y": 4}, "label": "a\\u0000b"}', "label"),
        (b'{"kind": "goto", "target": {"x": 3, "y": 4}, "label": "\\u001b[31mred"}', "label"),
        (b'{"kind": "goto", "target": {"x": 3, "y": 4}, "requester": "\\u0007"}', "requester"),
    ],
)
def test_a_bad_body_is_a_422_naming_its_field(server: Server, body: bytes, field: str) -> None:
    assert_names(post_raw(server, body), 422, field)


@pytest.mark.parametrize("content_type", [None, "text/plain", "application/x-www-form-urlencoded"])
def test_a_body_that_is_not_declared_json_is_a_415(
    server: Server, content_type: str | None
) -> None:
    headers = {} if content_type is None else {"content-type": content_type}
    r = httpx.post(f"{server.url}/api/v1/tasks", content=GOOD, headers=headers, timeout=30)
    if content_type is None:  # httpx adds none for raw content; make sure of it
        assert "content-type" not in r.request.headers
    assert_names(r, 415, "content-type")


def test_an_empty_idempotency_key_is_refused(server: Server) -> None:
    assert_names(post_raw(server, GOOD, {"Idempotency-Key": ""}), 422, "Idempotency-Key")
    head = (
        "POST /api/v1/tasks HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-type: application/json\r\n"
        f"idempotency-key:    \r\ncontent-length: {len(GOOD)}\r\nconnection: close\r\n\r\n"
    ).encode()
    answer = raw_request(server, head + GOOD)
    assert status_of(answer) == 422 and b"Idempotency-Key" in answer, answer[:300]


@pytest.mark.parametrize(
    ("method", "path"),
    [("PUT", "/api/v1/tasks"), ("PATCH", "/api/v1/robot"), ("PUT", "/api/v1/robot/estop")],
)
def test_a_known_path_with_the_wrong_method_is_a_405(
    server: Server, method: str, path: str
) -> None:
    r = httpx.request(method, f"{server.url}{path}", timeout=30)
    assert_names(r, 405, method)
    assert "allow" in r.headers


def test_a_bad_query_is_a_422_in_the_declared_shape(server: Server) -> None:
    r = httpx.get(f"{server.url}/api/v1/tasks?limit=abc", timeout=30)
    assert_names(r, 422, "limit")
    assert set(r.json()) <= {"detail", "field", "errors"}
    assert r.json().get("field") == "limit"


def test_a_lone_surrogate_in_the_raw_bytes_is_a_4xx_not_a_crash(server: Server) -> None:
    body = b'{"kind": "goto", "target": {"x": 3, "y": 4}, "label": "\xed\xa0\x80"}'
    head = (
        f"POST /api/v1/tasks HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-type: application/json\r\n"
        f"content-length: {len(body)}\r\nconnection: close\r\n\r\n"
    ).encode()
    answer = raw_request(server, head + body)
    assert 400 <= status_of(answer) < 500, answer[:300]


def test_after_all_of_it_nothing_was_created_and_the_loop_runs(server: Server) -> None:
    tasks = httpx.get(f"{server.url}/api/v1/tasks", timeout=30)
    assert tasks.status_code == 200 and tasks.json() == []
    health = httpx.get(f"{server.url}/healthz", timeout=30).json()
    assert health["loop"] is True and health["mode"] == "running"
    robot = httpx.get(f"{server.url}/api/v1/robot", timeout=30).json()
    assert robot["velocity"]["linear"] == pytest.approx(0.0, abs=1e-6)
