"""The hot routes (app.api.hot) answer exactly as the FastAPI routes they stand in for.

Each script of requests runs against two fresh services, one with the hot routes and one
without, and every answer (status, JSON body with ids and times masked, the headers that
matter) must be the same.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from tests.service.conftest import Service, open_service

GOTO = {"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_s": 60, "label": "near"}
JSON = {"content-type": "application/json"}
HEADERS = ("location", "retry-after", "www-authenticate", "idempotent-replayed", "content-type")
_ID = re.compile(r"[0-9a-f]{12}")
_WAIT = re.compile(r"retry in [0-9.]+ s")
_VOLATILE = {"requested_at", "deadline_at", "t", "at", "finished_at", "updated_at"}

Step = tuple[str, str, dict[str, Any]]
"""(method, path, httpx keyword arguments); ``{id}`` in a path is the last created task."""


def _mask(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: "*" if k in _VOLATILE else _mask(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_mask(v) for v in value]
    if isinstance(value, str):
        return _WAIT.sub("retry in <s> s", _ID.sub("<id>", value))
    return value


async def _play(svc: Service, steps: list[Step]) -> list[tuple[int, Any, dict[str, str]]]:
    out = []
    last_id = "000000000000"
    for method, path, kwargs in steps:
        r = await svc.client.request(method, path.replace("{id}", last_id), **kwargs)
        try:
            body: Any = r.json()
        except ValueError:
            body = r.text
        if r.status_code == 201:
            last_id = body["id"]
        headers = {h: _ID.sub("<id>", r.headers[h]) for h in HEADERS if h in r.headers}
        out.append((r.status_code, _mask(body), headers))
        await svc.cycles(1)
    return out


SCRIPTS: dict[str, tuple[dict[str, Any], list[Step]]] = {
    "create, read, cancel, cancel again": (
        {},
        [
            ("POST", "/api/v1/tasks", {"json": GOTO}),
            ("GET", "/api/v1/tasks/{id}", {}),
            ("DELETE", "/api/v1/tasks/{id}", {}),
            ("DELETE", "/api/v1/tasks/{id}", {}),
            ("DELETE", "/api/v1/tasks/nosuchtask00", {}),
            ("DELETE", "/api/v1/tasks/", {}),
            ("POST", "/api/v1/tasks", {"json": {"kind": "find", "object": "green-cup"}}),
        ],
    ),
    "bad bodies": (
        {},
        [
            ("POST", "/api/v1/tasks", {"content": b"{kind: goto", "headers": JSON}),
            ("POST", "/api/v1/tasks", {"content": b"", "headers": JSON}),
            ("POST", "/api/v1/tasks", {}),
            ("POST", "/api/v1/tasks", {"json": [1, 2]}),
            ("POST", "/api/v1/tasks", {"json": {**GOTO, "deadline": 5}}),
            ("POST", "/api/v1/tasks", {"json": {"kind": "fly"}}),
            ("POST", "/api/v1/tasks", {"json": {"kind": "goto", "target": {"x": 8, "y": 3}}}),
            ("POST", "/api/v1/tasks", {"json": {**GOTO, "deadline_at": "2020-01-01T00:00:00Z"}}),
            ("POST", "/api/v1/tasks", {"json": {"kind": "visit", "object": "unicorn"}}),
            ("POST", "/api/v1/tasks", {"content": b'{"kind":"goto","target":{"x":NaN,"y":1}}'}),
            (
                "POST",
                "/api/v1/tasks",
                {"content": b'{"kind":"goto"}', "headers": {"content-type": "text/plain"}},
            ),
            ("POST", "/api/v1/tasks", {"content": b"x" * 70_000, "headers": JSON}),
        ],
    ),
    "idempotency": (
        {},
        [
            ("POST", "/api/v1/tasks", {"json": GOTO, "headers": {"Idempotency-Key": "k1"}}),
            ("POST", "/api/v1/tasks", {"json": GOTO, "headers": {"Idempotency-Key": "k1"}}),
            (
                "POST",
                "/api/v1/tasks",
                {"json": {**GOTO, "label": "x"}, "headers": {"Idempotency-Key": "k1"}},
            ),
            ("POST", "/api/v1/tasks", {"json": GOTO, "headers": {"Idempotency-Key": "k" * 201}}),
        ],
    ),
    "limits": (
        {"max_active_tasks": 2, "rate_limit_per_s": 0.01, "rate_burst": 4},
        [
            ("POST", "/api/v1/tasks", {"json": GOTO}),
            ("POST", "/api/v1/tasks", {"json": GOTO}),
            ("POST", "/api/v1/tasks", {"json": GOTO}),
            ("DELETE", "/api/v1/tasks/{id}", {}),
            ("POST", "/api/v1/tasks", {"json": GOTO}),
            ("DELETE", "/api/v1/tasks/{id}", {}),
        ],
    ),
    "token": (
        {"api_token": "s3cret"},
        [
            ("POST", "/api/v1/tasks", {"json": GOTO}),
            ("POST", "/api/v1/tasks", {"json": GOTO, "headers": {"Authorization": "Bearer no"}}),
            (
                "POST",
                "/api/v1/tasks",
                {"json": GOTO, "headers": {"Authorization": "Bearer s3cret"}},
            ),
            ("DELETE", "/api/v1/tasks/{id}", {}),
            ("DELETE", "/api/v1/tasks/{id}", {"headers": {"Authorization": "Bearer s3cret"}}),
        ],
    ),
}


@pytest.mark.parametrize("name", list(SCRIPTS))
async def test_hot_routes_answer_like_the_fastapi_routes(tmp_path: Path, name: str) -> None:
    overrides, steps = SCRIPTS[name]
    answers = []
    for hot in (True, False):
        async with open_service(tmp_path / str(hot), hot_routes=hot, **overrides) as svc:
            answers.append(await _play(svc, steps))
    hot_answers, framework_answers = answers
    for step, mine, theirs in zip(steps, hot_answers, framework_answers, strict=True):
        assert mine == theirs, f"{step[0]} {step[1]}: hot {mine} != route {theirs}"
    assert len({status for status, _, _ in hot_answers}) > 1 or name == "token"


async def test_a_request_that_fails_validation_costs_one_rate_token(tmp_path: Path) -> None:
    async with open_service(tmp_path, rate_limit_per_s=0.01, rate_burst=2) as svc:
        bad = await svc.post({"kind": "fly"})
        good = await svc.post(GOTO)
        limited = await svc.post(GOTO)
    assert [bad.status_code, good.status_code, limited.status_code] == [422, 201, 429]
