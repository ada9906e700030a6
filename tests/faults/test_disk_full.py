"""A real full disk under a real server (issue 16, marked slow): SQLite really runs out of
room, not a simulated error, in two ways.

- ``tmpfs``: ``abbra serve`` keeps its database on a 2 MiB tmpfs that filler files take up:
  ``ENOSPC``, which SQLite reports as ``SQLITE_FULL`` ("database or disk is full"). No root
  needed: ``unshare --user --map-root-user --mount`` gives an unprivileged user a mount
  namespace of its own, where it may mount a tmpfs with a size limit; a holder process keeps
  it (and the tmpfs) alive, the server runs inside it through ``nsenter``, and the test
  reaches the files through ``/proc/<holder>/root``.
- ``fsize``: the server's file size limit (``RLIMIT_FSIZE``, set on the running process
  with ``prlimit``, ``SIGXFSZ`` ignored) stops the database's log growing: the write fails
  with ``EFBIG``, which SQLite reports as ``SQLITE_IOERR_WRITE`` ("disk I/O error").

While the disk is full: POSTs answer 503 with a body naming the store and SQLite's reason,
the loop keeps cycling, an e-stop zeroes the velocity (its latch is written once there is
room, unless a one-page write still fits: ``test_store_retries`` shows the unsaved latch
deterministically). Room is made again (fillers removed, limit lifted): POSTs succeed
without a restart. Then the database is copied away and served without any limit: every
task that was answered 201 is there, none that was answered 503, and the robot is still
e-stopped.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import httpx
import pytest

from tests.faults.conftest import Server, post, start
from tests.service.test_server import ROOT

pytestmark = pytest.mark.slow

DISK_KB = 2048
FAR = {"kind": "goto", "target": {"x": 18.0, "y": 12.0}, "deadline_s": 3600, "label": "far"}


class Disk(Protocol):
    """Where the server keeps its database, and how the test fills it up and frees it."""

    db: Path
    reason: str
    """SQLite's message when a write does not fit."""

    @property
    def prefix(self) -> tuple[str, ...]: ...

    def started(self, pid: int) -> None: ...

    def outside(self, name: str) -> Path: ...

    def fill(self, leave_kb: int) -> None: ...

    def free(self) -> None: ...


@dataclass
class TinyDisk:
    """A tmpfs of ``DISK_KB`` mounted at ``mount`` in the mount namespace of ``holder``."""

    holder: subprocess.Popen[str]
    mount: Path
    reason: str = "database or disk is full"

    @property
    def db(self) -> Path:
        return self.mount / "abbra.db"

    def started(self, pid: int) -> None:
        pass

    def outside(self, name: str) -> Path:
        """``name`` on the tmpfs, as this (outside) process reaches it."""
        return Path(f"/proc/{self.holder.pid}/root") / self.mount.relative_to("/") / name

    @property
    def prefix(self) -> tuple[str, ...]:
        """Run a command inside the holder's namespaces (where the tmpfs is mounted)."""
        pid = str(self.holder.pid)
        return ("nsenter", "-t", pid, "--user", "--mount", "--preserve-credentials", f"--wd={ROOT}")

    def fill(self, leave_kb: int) -> None:
        """Take all the free space but ``leave_kb`` with one more filler file."""
        stat = os.statvfs(self.outside(""))
        size = max(0, stat.f_bavail * stat.f_frsize - leave_kb * 1024)
        with self.outside(f"filler{len(self.fillers())}").open("wb") as f:
            for _ in range(size // 65536):
                f.write(bytes(65536))
            f.write(bytes(size % 65536))

    def fillers(self) -> list[Path]:
        return sorted(self.outside("").glob("filler*"))

    def free(self) -> None:
        for path in self.fillers():
            path.unlink()


IGNORE_XFSZ = (
    "import os, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
    "os.execv(sys.argv[1], sys.argv[1:])"
)
"""Run the rest of the command line with ``SIGXFSZ`` ignored (so a write past the file
size limit fails with ``EFBIG`` instead of killing the process)."""


@dataclass
class SizeLimit:
    """The server's ``RLIMIT_FSIZE``: "full" means no file may grow past its size now."""

    folder: Path
    reason: str = "disk I/O error"
    pid: int = 0

    @property
    def db(self) -> Path:
        return self.folder / "abbra.db"

    @property
    def prefix(self) -> tuple[str, ...]:
        return (sys.executable, "-c", IGNORE_XFSZ)

    def started(self, pid: int) -> None:
        self.pid = pid

    def outside(self, name: str) -> Path:
        return self.folder / name

    def fill(self, leave_kb: int) -> None:
        largest = max(path.stat().st_size for path in self.folder.glob("abbra.db*"))
        self._limit((largest + leave_kb * 1024, resource.RLIM_INFINITY))

    def free(self) -> None:
        self._limit((resource.RLIM_INFINITY, resource.RLIM_INFINITY))

    def _limit(self, limits: tuple[int, int]) -> None:
        """On the server and its loop process (which writes the store)."""
        pids = [self.pid]
        for task in Path(f"/proc/{self.pid}/task").iterdir():
            pids += [int(p) for p in (task / "children").read_text().split()]
        for pid in pids:
            resource.prlimit(pid, resource.RLIMIT_FSIZE, limits)


@pytest.fixture(params=["tmpfs", "fsize"])
def disk(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Disk]:
    if request.param == "fsize":
        (tmp_path / "limited").mkdir()
        yield SizeLimit(tmp_path / "limited")
        return
    mount = tmp_path / "disk"
    mount.mkdir()
    script = f'mount -t tmpfs -o size={DISK_KB}k abbra-tiny "$0" && echo ready && exec sleep 600'
    holder = subprocess.Popen(
        ["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", script, str(mount)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout is not None
        ready = holder.stdout.readline().strip()
        assert ready == "ready", holder.stderr.read() if holder.stderr else ready
        yield TinyDisk(holder, mount)
    finally:
        holder.kill()
        holder.wait(timeout=30)


def get(server: Server, path: str) -> Any:
    r = httpx.get(f"{server.url}{path}", timeout=30)
    assert r.status_code == 200, r.text
    return r.json()


def poll(what: str, done: Callable[[], bool], timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not done():
        assert time.monotonic() < deadline, f"not within {timeout_s} s: {what}"
        time.sleep(0.05)


def still(velocity: dict[str, float]) -> bool:
    return velocity["linear"] == 0.0 and velocity["angular"] == 0.0


def test_a_full_disk_refuses_with_503_keeps_the_robot_safe_and_loses_nothing(
    tmp_path: Path, servers: list[Server], disk: Disk
) -> None:
    server = start(servers, disk.db, prefix=disk.prefix, cwd=ROOT)
    disk.started(server.proc.pid)
    acked: list[str] = []
    refused: list[str] = []
    r = post(server, FAR)
    assert r.status_code == 201, r.text
    acked.append(r.json()["id"])
    poll("the robot drives", lambda: get(server, "/api/v1/robot")["velocity"]["linear"] > 0)

    disk.fill(leave_kb=384)
    full: dict[str, Any] | None = None
    for i in range(500):  # until the disk is full (a few dozen commits)
        headers = {"Idempotency-Key": f"k{i}"} if i % 2 else {}
        label = f"p{i}"
        r = post(server, {**FAR, "label": label, "target": {"x": 4.0, "y": 3.0}}, headers=headers)
        if r.status_code == 201:
            acked.append(r.json()["id"])
            continue
        assert r.status_code == 503, r.text
        refused.append(label)
        full = r.json()
        break
    assert full is not None, "the disk never filled"
    assert full["detail"].startswith("store:") and disk.reason in full["detail"]
    # The failed commit left part of the database's log allocated: a smaller write may fit
    # there. Take the rest of the disk; once that slack is used up, every POST is refused.
    disk.fill(leave_kb=0)
    in_a_row = 0
    for i in range(50):
        label = f"full{i}"
        r = post(server, {**FAR, "label": label}, headers={"Idempotency-Key": label})
        if r.status_code == 201:
            acked.append(r.json()["id"])
            in_a_row = 0
            continue
        assert r.status_code == 503 and disk.reason in r.json()["detail"], r.text
        refused.append(label)
        in_a_row += 1
        if in_a_row == 3:
            break
    assert in_a_row == 3, "POSTs still succeed on a full disk"
    retry_key = refused[-1]

    # The loop keeps running, and an e-stop still stops the robot (its latch waits).
    cycles = get(server, "/healthz")["cycles"]
    poll("the loop cycles", lambda: get(server, "/healthz")["cycles"] > cycles + 20)
    assert httpx.post(f"{server.url}/api/v1/robot/estop", timeout=30).status_code == 200
    poll("zero velocity", lambda: still(get(server, "/api/v1/robot")["velocity"]))
    assert get(server, "/healthz")["mode"] == "estopped"

    disk.free()  # space again: no restart needed
    poll("the latch saved", lambda: get(server, "/healthz")["store"]["estop_saved"])
    poll("the loop's writes saved", lambda: get(server, "/healthz")["store"]["unsaved"] == 0)
    r = post(server, {**FAR, "label": "after"}, headers={"Idempotency-Key": retry_key})
    assert r.status_code == 201, r.text  # a key refused while full is free again
    acked.append(r.json()["id"])
    assert still(get(server, "/api/v1/robot")["velocity"])
    assert server.stopped_gracefully()

    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("abbra.db", "abbra.db-wal"):
        if disk.outside(name).exists():
            shutil.copy(disk.outside(name), copy / name)
    again = start(servers, copy / "abbra.db")  # no limit now
    for task_id in acked:
        assert httpx.get(f"{again.url}/api/v1/tasks/{task_id}", timeout=30).status_code == 200
    labels = {t["label"] for t in get(again, "/api/v1/tasks?limit=1000")}
    assert len(acked) > 3 and not labels & set(refused)
    assert get(again, "/api/v1/robot")["mode"] == "estopped"
    assert again.stopped_gracefully()
