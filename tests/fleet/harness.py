"""Real processes for the fault tests: ``abbra fleet`` and ``abbra agent`` children.

Each child runs this checkout (``PYTHONPATH``), logs to a file in the test's folder and is
killed by :meth:`Procs.close` (the tests' ``finally``); waits are bounded polls.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from app.fleet.natsserver import free_port

REPO = Path(__file__).resolve().parents[2]


def poll(check: Callable[[], Any], timeout_s: float, what: str, every_s: float = 0.1) -> Any:
    """Call ``check`` until it returns something truthy (returned), or AssertionError."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            got = check()
        except (httpx.HTTPError, OSError):
            got = None
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(every_s)


class Procs:
    def __init__(self, folder: Path, nats_url: str, speed: float = 5.0) -> None:
        self.folder = folder
        self.nats_url = nats_url
        self.speed = speed
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.children: dict[str, subprocess.Popen[bytes]] = {}
        self.env = {**os.environ, "PYTHONPATH": str(REPO)}
        self.env.pop("ABBRA_API_TOKEN", None)

    def _spawn(self, name: str, args: list[str]) -> None:
        log = open(self.folder / f"{name}.log", "ab")  # noqa: SIM115 - the child owns it
        cmd = [sys.executable, "-m", "app.cli", *args]
        self.children[name] = subprocess.Popen(
            cmd, stdout=log, stderr=log, stdin=subprocess.DEVNULL, env=self.env, cwd=self.folder
        )
        log.close()

    def fleet(self) -> None:
        self._spawn("fleet", ["fleet", "--nats", self.nats_url, "--port", str(self.port),
                              "--db", str(self.folder / "fleet.db"), "--speed", str(self.speed),
                              "--log-level", "warning"])  # fmt: skip

    def agent(self, rid: str, pose: str) -> None:
        self._spawn(rid, ["agent", "--nats", self.nats_url, "--robot-id", rid, "--speed",
                          str(self.speed), "--db", str(self.folder / f"{rid}.db"),
                          "--start-pose", pose])  # fmt: skip

    def kill(self, name: str) -> None:
        proc = self.children.pop(name)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)

    def close(self) -> None:
        for proc in self.children.values():
            proc.terminate()
        for proc in self.children.values():
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        self.children.clear()

    # -- the API ------------------------------------------------------------------------
    def get(self, path: str) -> Any:
        r = httpx.get(self.base + path, timeout=5.0)
        r.raise_for_status()
        return r.json()

    def post(self, path: str, body: Any = None) -> httpx.Response:
        return httpx.post(self.base + path, json=body, timeout=10.0)

    def alive(self) -> set[str]:
        return {r["id"] for r in self.get("/api/v1/robots") if r["alive"]}

    def tasks(self) -> list[dict[str, Any]]:
        return list(self.get("/api/v1/tasks?limit=10000"))
