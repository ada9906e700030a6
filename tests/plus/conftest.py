"""The in-process service of ``tests/service`` (simulated clock, fake driver), reused here."""

from __future__ import annotations

from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.service.conftest import Service, open_service


@pytest.fixture
async def svc(tmp_path: Path) -> AsyncIterator[Service]:
    async with open_service(tmp_path) as service:
        yield service
