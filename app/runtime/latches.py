"""What a robot keeps across restarts besides its tasks: the e-stop latch and its clock.

An emergency stop is a latch: engaged, it holds through SIGTERM and kill -9 until released.
The stop never waits for the disk: the latch is written first to a :class:`LatchFile` beside
the database (made at start, then only overwritten in place, so a full disk or a read-only
database does not stop it), then to the store, which writes it again every cycle until it
commits (:mod:`app.store_unsaved`, docs/reliability.md). A restart is engaged when either the
file or the store says so. The robot clock never runs backwards: its time is queued for the
store about once a robot second and a restart resumes from it.
"""

from __future__ import annotations

import asyncio
import logging
import os
import weakref
from typing import Any

from app.clock import Clock
from app.store import Rows, Store

ESTOP_KEY = "estop"
CLOCK_KEY = "robot_t"

log = logging.getLogger("abbra.runtime")


class LatchFile:
    """``DB.estop``: ``1`` engaged, ``0`` released, written in place (``pwrite`` + ``fsync``)."""

    SIZE = 16

    def __init__(self, db_path: str) -> None:
        self.path = f"{db_path}.estop"
        self.fd: int | None = None

    def open(self) -> str | None:
        """Make (or read) the file; its value, or ``None`` (none yet, or not possible)."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            data = os.pread(fd, self.SIZE, 0)
            if len(data) < self.SIZE:
                os.pwrite(fd, b"-".ljust(self.SIZE, b"\n"), 0)
                os.fsync(fd)
        except OSError as exc:
            log.warning(
                "e-stop latch file %s unavailable (%s): the store alone keeps it", self.path, exc
            )
            return None
        self.fd = fd
        weakref.finalize(self, os.close, fd)
        value = data[:1].decode("ascii", "replace")
        return value if value in ("0", "1") else None

    def write(self, value: str) -> None:
        if self.fd is None:
            return
        try:
            os.pwrite(self.fd, value.encode().ljust(self.SIZE, b"\n"), 0)
            os.fsync(self.fd)
        except OSError as exc:
            log.error("e-stop latch file %s not written (%s)", self.path, exc)


_files: weakref.WeakKeyDictionary[Store, LatchFile] = weakref.WeakKeyDictionary()


async def restore(store: Store, clock: Clock) -> bool:
    """Resume ``clock`` from the stored robot time; whether the e-stop is engaged."""
    t_s, estop = await asyncio.to_thread(
        lambda: (store.get_meta(CLOCK_KEY), store.get_meta(ESTOP_KEY))
    )
    if t_s is not None:
        clock.resume(float(t_s))
    in_file = None
    if store.path != ":memory:":
        latch = _files[store] = LatchFile(store.path)
        in_file = await asyncio.to_thread(latch.open)
    engaged = "1" in (estop, in_file)
    if in_file is not None and in_file != (estop or "0"):
        log.warning("e-stop latch: the store says %s, the latch file %s: %s", estop, in_file,
                    "engaged" if engaged else "released")  # fmt: skip
    return engaged


async def save_estop(store: Store, engaged: bool) -> None:
    """Commit the latch (the stop has already been sent): to the latch file, then the store."""
    value = "1" if engaged else "0"
    latch = _files.get(store)
    if latch is not None:
        await asyncio.to_thread(latch.write, value)
    stamp = store.unsaved.keep(ESTOP_KEY, value)
    try:
        await store.write(Rows(meta_rows=((ESTOP_KEY, value),)))
    except Exception as exc:
        what = "engaged (the robot is stopped)" if engaged else "released"
        log.error(
            "store: e-stop %s but not saved (%s); written again until the store works "
            "(a restart before then comes back as last saved)", what, exc,
        )  # fmt: skip
        return
    store.unsaved.saved(ESTOP_KEY, stamp)


def health(store: Store) -> dict[str, Any]:
    """What the store could not commit yet (``CycleState.store``, ``/healthz``)."""
    unsaved = store.unsaved
    return {
        "unsaved": len(unsaved),
        "unsaved_tasks": unsaved.tasks,
        "estop_saved": unsaved.meta(ESTOP_KEY) is None,  # the latest engage or release
        "dropped": unsaved.dropped,
        "errors": len(store.errors),
    }


def keep_time(store: Store, t_s: float) -> None:
    """Queue the robot time for the next restart."""
    store.set_meta_nowait(CLOCK_KEY, repr(t_s))
