"""What a robot keeps across restarts besides its tasks: the e-stop latch and its clock.

An emergency stop is a latch: engaged, it holds through SIGTERM and kill -9 until someone
releases it, so it is committed to the store before the stop is acknowledged. The stop
itself never waits for the disk: when the store cannot save the latch (disk full, I/O
error), the robot is stopped all the same, the command answers as usual, and the latch's
newest state (engaged, or released) is kept in the store's unsaved writes
(:mod:`app.store_unsaved`), which the loop writes again with every cycle until it commits.
Meanwhile ``/healthz`` (``store.estop_saved``), the ``abbra_estop_unsaved`` gauge and the
log say so: a restart before then comes back with the latch as last stored. The robot clock
never runs backwards: the loop writes its time about once a robot second (a queued write,
never a wait), and a restart resumes from the last one written.
"""

from __future__ import annotations

import asyncio
import logging

from app.runtime.clock import Clock
from app.store import Rows, Store

ESTOP_KEY = "estop"
CLOCK_KEY = "robot_t"

log = logging.getLogger("abbra.runtime")


async def restore(store: Store, clock: Clock) -> bool:
    """Resume ``clock`` from the stored robot time; whether the e-stop was engaged."""
    t_s, estop = await asyncio.to_thread(
        lambda: (store.get_meta(CLOCK_KEY), store.get_meta(ESTOP_KEY))
    )
    if t_s is not None:
        clock.resume(float(t_s))
    return estop == "1"


async def save_estop(store: Store, engaged: bool) -> None:
    """Commit the latch (the stop has already been sent to the driver); if the store
    cannot, it stays among the store's unsaved writes, written again until it can."""
    value = "1" if engaged else "0"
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
