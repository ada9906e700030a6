"""The CLI verbs' own checks: bad input names the option and exits 2 before any request."""

from __future__ import annotations

import argparse
import socket

import pytest

from app.client.cli import register


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="abbra")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    status: int = args.func(args)
    return status


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
    return port


NOWHERE = "http://127.0.0.1:9"  # never contacted: these fail before any request


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["task", "add", "goto"], "--x/--y: kind 'goto' needs a target"),
        (["task", "add", "drop", "--x", "1"], "--x/--y: give both coordinates"),
        (["task", "add", "goto", "--x", "nan", "--y", "1"], "--x: must be a finite number"),
        (["task", "add", "find"], "--object: kind 'find' needs an object name"),
        (["task", "add", "pick", "--object", "ball", "--deadline", "-3"], "--deadline: must be"),
        (["task", "add", "visit", "--object", "red", "--preferred"], "--preferred: needs"),
        (["task", "add", "visit", "--object", "red", "--start-by"], "--start-by: needs"),
        (
            ["task", "add", "visit", "--object", "red", "--deadline-at", "tomorrow"],
            "--deadline-at: not an ISO 8601 time",
        ),
        (["task", "add", "goto", "--x", "1", "--y", "2", "--label", " "], "--label: must not"),
        (["task", "list", "--status", "done"], "--status: must be one of"),
        (["task", "list", "--limit", "0"], "--limit: must be positive"),
        (["watch", "--types", "auction,tsk"], "--types: unknown type(s) tsk"),
        (["watch", "--count", "0"], "--count: must be positive"),
        (["estop", "--timeout", "0"], "--timeout: must be a positive number"),
        (["release", "--url", "localhost:8000"], "--url: must start with http://"),
    ],
)
def test_bad_input_names_the_option_and_exits_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _run(argv if "--url" in argv else [*argv, "--url", NOWHERE]) == 2
    assert message in capsys.readouterr().err


def test_an_unknown_kind_is_an_argparse_usage_error() -> None:
    with pytest.raises(SystemExit) as caught:
        _run(["task", "add", "fly"])
    assert caught.value.code == 2


def test_no_server_is_a_readable_error_with_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    url = f"http://127.0.0.1:{_closed_port()}"
    assert _run(["task", "list", "--url", url]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"abbra: cannot reach the ABBRA service at {url}")


def test_the_url_comes_from_abbra_url_when_not_given(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"http://127.0.0.1:{_closed_port()}"
    monkeypatch.setenv("ABBRA_URL", url)
    assert _run(["release"]) == 1
    assert url in capsys.readouterr().err
