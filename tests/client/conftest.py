"""A real uvicorn server on a free loopback port, in a thread of the test process.

The socket is bound before the server starts (no port race) and the fixture returns once
uvicorn reports it has started (an event, not a sleep). The simulated robot runs 20 times
faster than real time so short trips finish in a fraction of a second.
"""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import uvicorn

STARTUP_TIMEOUT_S = 60.0


@dataclass(frozen=True, slots=True)
class Live:
    url: str
    token: str | None
    db: Path


class _Server(uvicorn.Server):
    def __init__(self, config: uvicorn.Config) -> None:
        super().__init__(config)
        self.ready = threading.Event()

    async def startup(self, sockets: list[socket.socket] | None = None) -> None:
        await super().startup(sockets=sockets)
        self.ready.set()

    def install_signal_handlers(self) -> None:  # the test runner keeps its own
        pass


def settings_for(db: Path, **overrides: Any) -> Any:
    from app.settings import Settings

    values: dict[str, Any] = {"db": str(db), "speed": 20.0, "driver": "sim"} | overrides
    return Settings(**values)


def serve(db: Path, token: str | None = None, **overrides: Any) -> Iterator[Live]:
    from app.api.app import create_app

    app = create_app(settings_for(db, api_token=token, **overrides))
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    config = uvicorn.Config(app, log_level="warning", lifespan="on")
    server = _Server(config)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        if not server.ready.wait(STARTUP_TIMEOUT_S) or server.should_exit:
            raise RuntimeError("uvicorn did not start")
        yield Live(f"http://127.0.0.1:{port}", token, db)
    finally:
        server.should_exit = True
        thread.join(timeout=30)
        sock.close()


@pytest.fixture
def live(tmp_path: Path) -> Iterator[Live]:
    """An open server (no token)."""
    yield from serve(tmp_path / "open.db")


@pytest.fixture
def guarded(tmp_path: Path) -> Iterator[Live]:
    """A server that needs ``Authorization: Bearer s3cret``."""
    yield from serve(tmp_path / "guarded.db", token="s3cret")
