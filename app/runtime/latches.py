"""What a robot keeps across restarts besides its tasks: the e-stop latch and its clock.

An emergency stop is a latch: engaged, it holds through SIGTERM and kill -9 until someone
releases it, so it is committed to the store before the stop is acknowledged. The stop
itself never waits for the disk: when the store cannot save the latch (disk full, I/O
error), the robot is stopped all the same, the command answers as usual, and the latch's
newest state (engaged, or released) is kept in the store's unsaved writes
(:mod:`app.store_unsaved`), which the loop writes again with every cycle until it commits.
Meanwhile ``/healthz`` (``store.estop_saved``), the ``abbra_estop_unsaved`` gauge and the
log say so. A restart before then still comes back stopped: every change is first written to
a :class:`LatchFile` beside the database, a file made at start and afterwards only
overwritten in place (no new disk blocks, so a full disk or a read-only database does not stop
it), and a restart is engaged when either the file or the store says so (the safe side: a
release that only one of them kept comes back engaged, and is reported). The robot clock
never runs backwards: the loop writes its time about once a robot second (a queued write,
never a wait), and a restart resumes from the last one written.
"""

from __future__ import annotations

import asyncio
import logging
import os
import weakref

from app.runtime.clock import Clock
from app.store import Rows, Store

ESTOP_KEY = "estop"
CLOCK_KEY = "robot_t"

log = logging.getLogger("abbra.runtime")


class LatchFile:
    """``DB.estop`` beside the database: ``1`` engaged, ``0`` released, in a block written
    once at start and then only in place (``pwrite`` + ``fsync``)."""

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

    def write(self, value: str) -> bool:
        if self.fd is None:
            return False
        try:
            os.pwrite(self.fd, value.encode().ljust(self.SIZE, b"\n"), 0)
            os.fsync(self.fd)
        except OSError as exc:
            log.error("e-stop latch file %s not written (%s)", self.path, exc)
            return False
        return True


_files: weakref.WeakKeyDictionary[Store, LatchFile] = weakref.WeakKeyDictionary()


async def restore(store: Store, clock: Clock) -> bool:
    """Resume ``clock`` from the stored robot time; whether the e-stop was engaged (by the
    store or the latch file)."""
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
    """Commit the latch (the stop has already been sent to the driver): first to the latch
    file, then to the store; if the store cannot, it stays among the store's unsaved
    writes, written again until it can."""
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


def saved(store: Store) -> bool:
    """Whether the store holds the latest e-stop engage or release."""
    return store.unsaved.meta(ESTOP_KEY) is None


def keep_time(store: Store, t_s: float) -> None:
    """Queue the robot time for the next restart."""
    store.set_meta_nowait(CLOCK_KEY, repr(t_s))
