"""Limits (active tasks, request rate) answer 429; the bearer token guards every change."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.serve import check_settings, serve, settings_from_args
from app.settings import Settings, is_loopback
from tests.service.conftest import open_service

GOTO = {"kind": "goto", "target": {"x": 4, "y": 2}}


async def test_too_many_active_tasks_is_429_until_one_finishes(tmp_path: Path) -> None:
    async with open_service(tmp_path, max_active_tasks=3) as svc:
        ids = [(await svc.post(GOTO)).json()["id"] for _ in range(3)]
        r = await svc.post(GOTO)
        assert r.status_code == 429 and "active tasks" in r.json()["detail"]
        assert "retry-after" in r.headers
        await svc.client.delete(f"/api/v1/tasks/{ids[0]}")
        assert (await svc.post(GOTO)).status_code == 201


async def test_request_rate_past_the_bucket_is_429_with_retry_after(tmp_path: Path) -> None:
    async with open_service(tmp_path, rate_limit_per_s=1.0, rate_burst=3) as svc:
        codes = [(await svc.post(GOTO)).status_code for _ in range(5)]
        assert codes == [201, 201, 201, 429, 429]
        r = await svc.post(GOTO)
        assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1
        assert "rate" in r.json()["detail"]
        assert (await svc.client.get("/api/v1/tasks")).status_code == 200  # reads are free
        assert (await svc.client.post("/api/v1/robot/estop")).status_code == 200  # never limited


async def test_with_a_token_every_change_needs_the_bearer(tmp_path: Path) -> None:
    async with open_service(tmp_path, api_token="s3cret") as svc:
        good = {"Authorization": "Bearer s3cret"}
        for headers in ({}, {"Authorization": "Bearer nope"}, {"Authorization": "s3cret"}):
            r = await svc.post(GOTO, headers=headers)
            assert r.status_code == 401 and "authorization" in r.json()["detail"]
            assert r.headers["www-authenticate"] == "Bearer"
        created = await svc.post(GOTO, headers=good)
        assert created.status_code == 201
        task_id = created.json()["id"]
        assert (await svc.client.delete(f"/api/v1/tasks/{task_id}")).status_code == 401
        assert (await svc.client.post("/api/v1/robot/estop")).status_code == 401
        assert (await svc.client.post("/api/v1/robot/release")).status_code == 401
        assert svc.loop.estopped is False
        assert (await svc.client.get("/api/v1/tasks")).status_code == 200
        assert (await svc.client.get(f"/api/v1/tasks/{task_id}")).status_code == 200
        r = await svc.client.delete(f"/api/v1/tasks/{task_id}", headers=good)
        assert r.status_code == 200
        assert (await svc.client.post("/api/v1/robot/estop", headers=good)).status_code == 200


def test_loopback_hosts_are_recognised() -> None:
    assert all(is_loopback(h) for h in ("127.0.0.1", "localhost", "::1", "127.1.2.3"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "192.168.1.5", "::", "example.org"))


def _args(**kw: object) -> argparse.Namespace:
    values: dict[str, object] = dict.fromkeys(
        (
            "host",
            "port",
            "driver",
            "scenario",
            "db",
            "speed",
            "rate_hz",
            "seed",
            "max_active_tasks",
            "rate_limit",
            "late_policy",
            "web_dir",
        )
    )
    values.update(insecure=False, log_level="info")
    values.update(kw)
    return argparse.Namespace(**values)


def test_serve_refuses_a_public_address_without_a_token(
    monkeypatch: object, capsys: object
) -> None:
    status = serve(_args(host="0.0.0.0"))
    assert status == 2
    err = capsys.readouterr().err  # type: ignore[attr-defined]
    assert "ABBRA_API_TOKEN" in err and "--insecure" in err
    assert check_settings(Settings(host="0.0.0.0", insecure=True)) is None
    assert check_settings(Settings(host="0.0.0.0", api_token="t")) is None
    assert check_settings(Settings()) is None


def test_serve_options_override_settings_and_bad_values_name_the_option() -> None:
    s = settings_from_args(_args(port=9001, speed=20.0, db="x.db", rate_hz=50.0))
    assert (s.port, s.speed, s.db, s.rate_hz) == (9001, 20.0, "x.db", 50.0)
    assert s.period_s == 0.02
    try:
        settings_from_args(_args(speed=-1.0))
    except ValueError as exc:
        assert "--speed" in str(exc)
    else:
        raise AssertionError("a negative speed was accepted")
    assert "--speed" in (check_settings(Settings(driver="rmp-can", speed=5.0)) or "")


def test_serve_names_a_bad_scenario_and_exits_2(tmp_path: Path, capsys: object) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[world]\nsize = [-1, 3]\n')
    assert serve(_args(scenario=str(bad), db=str(tmp_path / "x.db"))) == 2
    err = capsys.readouterr().err  # type: ignore[attr-defined]
    assert "--scenario" in err and "size" in err
    assert serve(_args(scenario="no-such-scenario", db=str(tmp_path / "x.db"))) == 2
