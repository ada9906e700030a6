"""The OpenAPI document describes what the server really answers: schemathesis runs every
check it has (``--checks all``; ``schemathesis.toml`` beside this file says why 422 answers
schema-valid data and why ``use_after_free`` is off) against a real server on loopback, and
finds nothing (issue 16, marked slow)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.faults.conftest import Server, start

pytestmark = pytest.mark.slow

HERE = Path(__file__).resolve().parent


def test_schemathesis_finds_no_failure(tmp_path: Path, servers: list[Server]) -> None:
    server = start(servers, tmp_path / "st.db", "--rate-limit", "100000", "--speed", "5")
    schemathesis = Path(sys.executable).with_name("schemathesis")
    done = subprocess.run(
        [
            str(schemathesis), "--config-file", str(HERE / "schemathesis.toml"), "--no-color",
            "run", f"{server.url}/openapi.json", "--checks", "all",
            "--exclude-checks", "use_after_free",
            "--max-examples", "25", "--workers", "1", "--seed", "1",
            "--max-time", "240", "--request-timeout", "30",
        ],
        cwd=tmp_path, capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-6000:] + done.stderr[-2000:]
    assert "passed" in done.stdout
