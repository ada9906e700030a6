"""The ``abbra`` verbs against a real server: what they print, and their exit statuses."""

from __future__ import annotations

import json

import pytest

from app.cli import main
from tests.client.conftest import Live


def _abbra(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``abbra ARGV...`` through the real entry point."""
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_task_add_list_get_cancel_round_trip(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _abbra(capsys, "estop", "--url", live.url)[0] == 0  # no task finishes before its cancel
    status, out, _ = _abbra(
        capsys, "task", "add", "goto", "--x", "12", "--y", "3", "--deadline", "600",
        "--label", "kitchen", "--url", live.url, "--json",
    )  # fmt: skip
    assert status == 0
    task = json.loads(out)
    assert (task["kind"], task["label"], task["constraint"]) == ("goto", "kitchen", "critical")

    status, out, _ = _abbra(
        capsys, "task", "add", "find", "--object", "green-cup", "--deadline", "900",
        "--preferred", "--requester", "ana", "--url", live.url,
    )  # fmt: skip
    assert status == 0 and out.startswith("created ") and "find" in out and "preferred" in out

    status, out, _ = _abbra(
        capsys, "task", "add", "goto", "--x", "3", "--y", "3", "--deadline", "5", "--start-by",
        "--url", live.url, "--json",
    )  # fmt: skip
    assert status == 0 and json.loads(out)["reading"] == "start"

    status, out, _ = _abbra(capsys, "task", "list", "--url", live.url)
    assert status == 0
    header, *rows = out.splitlines()
    assert header.split()[:3] == ["ID", "KIND", "STATUS"]
    assert len(rows) == 3 and task["id"] in out and "kitchen" in out

    status, out, _ = _abbra(capsys, "task", "get", task["id"], "--events", "--url", live.url)
    assert status == 0 and out.startswith(task["id"]) and "#1 " in out

    status, out, _ = _abbra(capsys, "task", "cancel", task["id"], "--url", live.url)
    assert status == 0 and out.startswith(f"cancelled {task['id']}") and "cancelled" in out

    status, out, _ = _abbra(capsys, "task", "list", "--status", "cancelled", "--url", live.url)
    assert status == 0 and len(out.splitlines()) == 2


def test_the_service_rejecting_input_is_exit_2_with_its_message(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, err = _abbra(
        capsys, "task", "add", "goto", "--x", "8", "--y", "3", "--url", live.url
    )
    assert (status, out) == (2, "")
    assert err.startswith("abbra: HTTP 422 on POST /api/v1/tasks: target:")

    status, _, err = _abbra(
        capsys, "task", "add", "visit", "--object", "unicorn", "--url", live.url
    )
    assert status == 2 and "object" in err


def test_an_unknown_task_is_exit_1_naming_it(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = _abbra(capsys, "task", "get", "nope", "--url", live.url)
    assert status == 1 and "HTTP 404" in err and "nope" in err
    status, _, err = _abbra(capsys, "task", "cancel", "nope", "--url", live.url)
    assert status == 1 and "HTTP 404" in err


def test_estop_and_release_report_the_robot_mode(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _abbra(capsys, "estop", "--url", live.url)[:2] == (
        0,
        "emergency stop: robot mode estopped\n",
    )
    assert _abbra(capsys, "release", "--url", live.url)[:2] == (0, "released: robot mode running\n")


def test_watch_prints_the_snapshot_then_the_types_asked_for(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, _ = _abbra(capsys, "watch", "--count", "1", "--url", live.url)
    assert status == 0 and " snapshot " in out and "robot running" in out

    status, out, _ = _abbra(
        capsys, "watch", "--types", "metrics", "--count", "2", "--idle-timeout", "30",
        "--url", live.url,
    )  # fmt: skip
    lines = out.splitlines()
    assert status == 0 and len(lines) == 2
    assert all(" metrics " in line and "jitter p99" in line for line in lines)

    status, out, _ = _abbra(
        capsys, "watch", "--types", "robot", "--count", "1", "--json", "--url", live.url
    )
    assert status == 0 and json.loads(out)["type"] == "robot"


def test_a_token_comes_from_the_option_or_the_environment(
    guarded: Live, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("ABBRA_API_TOKEN", raising=False)
    status, _, err = _abbra(capsys, "estop", "--url", guarded.url)
    assert status == 1 and "HTTP 401" in err and "authorization" in err
    status, _, err = _abbra(capsys, "watch", "--count", "1", "--url", guarded.url)
    assert status == 1 and ("HTTP 401" in err or "HTTP 403" in err)

    assert _abbra(capsys, "estop", "--url", guarded.url, "--token", "s3cret")[0] == 0
    monkeypatch.setenv("ABBRA_API_TOKEN", "s3cret")
    assert _abbra(capsys, "release", "--url", guarded.url)[0] == 0
    status, out, _ = _abbra(capsys, "watch", "--count", "1", "--url", guarded.url)
    assert status == 0 and " snapshot " in out


def test_add_with_wait_exits_0_once_the_task_completed(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, _ = _abbra(
        capsys, "task", "add", "goto", "--x", "3", "--y", "3", "--wait", "--wait-timeout", "60",
        "--url", live.url,
    )  # fmt: skip
    created, ended = out.splitlines()
    assert status == 0 and created.startswith("created ") and ended.startswith("ended ")
    assert " completed " in ended
    task_id = ended.split()[1]
    status, out, _ = _abbra(capsys, "task", "wait", task_id, "--url", live.url)
    assert status == 0 and " completed " in out


def test_waiting_for_a_cancelled_task_exits_1(
    live: Live, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _abbra(capsys, "estop", "--url", live.url)[0] == 0
    status, out, _ = _abbra(
        capsys, "task", "add", "goto", "--x", "12", "--y", "3", "--json", "--url", live.url
    )
    task_id = json.loads(out)["id"]
    assert _abbra(capsys, "task", "cancel", task_id, "--url", live.url)[0] == 0
    status, out, _ = _abbra(capsys, "task", "wait", task_id, "--url", live.url)
    assert status == 1 and " cancelled " in out
    status, _, err = _abbra(
        capsys, "task", "add", "find", "--object", "red-ball", "--wait", "--wait-timeout", "0",
        "--url", live.url,
    )  # fmt: skip
    assert status == 2 and "--wait-timeout: must be a positive" in err
