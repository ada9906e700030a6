"""Shared fixture: each bundled scenario runs once per test session (they are deterministic)."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from app.scenarios.loader import load_scenario
from app.scenarios.runner import RunResult, run_scenario


@pytest.fixture(scope="session")
def paper_run() -> Callable[[str], RunResult]:
    cache: dict[str, RunResult] = {}

    def run(name: str) -> RunResult:
        if name not in cache:
            cache[name] = run_scenario(load_scenario(name))
        return cache[name]

    return run
