"""The ``abbra`` entry point: help, version, and a reader that goes away early."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.cli import main


def test_help_lists_every_verb(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for verb in ("serve", "scenario", "task", "watch", "estop", "release", "bench"):
        assert verb in out


def test_a_closed_pipe_is_not_an_error() -> None:
    # `abbra scenario list | head -1`: the reader closes the pipe after one line.
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "scenario", "list"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert first.startswith(b"paper-1.1")
    assert b"BrokenPipeError" not in err
    assert proc.returncode == 0
