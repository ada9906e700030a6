"""Bad input gets a 4xx JSON body naming the problem, and never moves the robot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from app.robot.driver import STOP
from tests.service.conftest import Service, open_service

GOTO = {"kind": "goto", "target": {"x": 4, "y": 2}}

BAD: list[tuple[str, Any, str]] = [
    ("unknown kind", {"kind": "fly", "target": {"x": 1, "y": 1}}, "kind"),
    ("unknown object", {"kind": "visit", "object": "unicorn"}, "unicorn"),
    ("target outside the map", {"kind": "goto", "target": {"x": 25, "y": 3}}, "target"),
    ("target inside a wall", {"kind": "goto", "target": {"x": 8, "y": 3}}, "target"),
    ("negative deadline", {**GOTO, "deadline_s": -5}, "deadline_s"),
    ("zero deadline", {**GOTO, "deadline_s": 0}, "deadline_s"),
    ("deadline in the past", {**GOTO, "deadline_at": "2029-12-31T23:00:00Z"}, "deadline_at"),
    ("two deadlines", {**GOTO, "deadline_s": 5, "deadline_at": "2031-01-01T00:00:00Z"}, "deadline"),
    ("goto without a target", {"kind": "goto"}, "target"),
    ("pick without an object", {"kind": "pick"}, "object"),
    ("unknown field", {**GOTO, "deadline": 5}, "deadline"),
    ("bad constraint", {**GOTO, "deadline_s": 5, "constraint": "maybe"}, "constraint"),
    ("target not numbers", {"kind": "goto", "target": {"x": "a", "y": 2}}, "x"),
    ("not an object", [1, 2, 3], "body"),
    ("empty label", {**GOTO, "label": ""}, "label"),
]


@pytest.mark.parametrize(("case", "body", "named"), BAD, ids=[c for c, _, _ in BAD])
async def test_bad_task_is_422_naming_the_problem(
    svc: Service, case: str, body: Any, named: str
) -> None:
    r = await svc.post(body)
    assert r.status_code == 422, r.text
    assert named in r.text


@pytest.mark.parametrize("raw", ["NaN", "Infinity", "-Infinity", "1e999"])
async def test_non_finite_numbers_are_refused(svc: Service, raw: str) -> None:
    text = '{"kind": "goto", "target": {"x": ' + raw + ', "y": 2}}'
    r = await svc.client.post(
        "/api/v1/tasks", content=text, headers={"content-type": "application/json"}
    )
    assert r.status_code == 422
    assert "finite" in r.text and '"x"' in r.text


async def test_malformed_json_is_422(svc: Service) -> None:
    r = await svc.client.post(
        "/api/v1/tasks", content=b"{kind: goto", headers={"content-type": "application/json"}
    )
    assert r.status_code == 422
    assert "json" in r.text.lower()


async def test_oversized_declared_body_is_413(svc: Service) -> None:
    huge = {"kind": "goto", "target": {"x": 4, "y": 2}, "label": "x" * 100_000}
    r = await svc.post(huge)
    assert r.status_code == 413
    assert r.json()["field"] == "body" and "limit" in r.json()["detail"]


async def test_oversized_streamed_body_is_413(svc: Service) -> None:
    async def chunks() -> Any:
        for _ in range(100):
            yield b" " * 1024

    r = await svc.client.post(
        "/api/v1/tasks", content=chunks(), headers={"content-type": "application/json"}
    )
    assert r.status_code == 413


async def test_kind_needing_a_missing_resource_names_it(tmp_path: Path) -> None:
    async with open_service(tmp_path, resources=frozenset({"drive", "camera"})) as svc:
        r = await svc.post({"kind": "pick", "object": "red-ball"})
        assert r.status_code == 422
        assert "gripper" in r.json()["detail"] and r.json()["field"] == "kind"
        ok = await svc.post({"kind": "find", "object": "green-cup"})
        assert ok.status_code == 201


async def test_bad_input_creates_nothing_and_never_moves_the_robot(svc: Service) -> None:
    for _, body, _ in BAD:
        await svc.post(body)
    await svc.cycles(20)
    assert (await svc.client.get("/api/v1/tasks")).json() == []
    assert all(w.get("drive") in (None, STOP) for w in svc.driver.writes)
    robot = (await svc.client.get("/api/v1/robot")).json()
    assert robot["pose"] == {"x": 2.0, "y": 2.0, "heading": 0.0}
    assert svc.loop.cycles == 20
