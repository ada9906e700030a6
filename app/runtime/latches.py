"""What a robot keeps across restarts besides its tasks: the e-stop latch and its clock.

An emergency stop is a latch: engaged, it holds through SIGTERM and kill -9 until someone
releases it, so it is committed to the store before the stop is acknowledged. The robot clock
never runs backwards: the loop writes its time about once a robot second (a queued write,
never a wait), and a restart resumes from the last one written.
"""

from __future__ import annotations

import asyncio

from app.runtime.clock import Clock
from app.runtime.errors import Unavailable
from app.store import Store

ESTOP_KEY = "estop"
CLOCK_KEY = "robot_t"


async def restore(store: Store, clock: Clock) -> bool:
    """Resume ``clock`` from the stored robot time; whether the e-stop was engaged."""
    t_s, estop = await asyncio.to_thread(
        lambda: (store.get_meta(CLOCK_KEY), store.get_meta(ESTOP_KEY))
    )
    if t_s is not None:
        clock.resume(float(t_s))
    return estop == "1"


async def save_estop(store: Store, engaged: bool) -> None:
    """Commit the latch (the stop has already been sent to the driver); ``Unavailable``
    when the store cannot."""
    try:
        await store.set_meta(ESTOP_KEY, "1" if engaged else "0")
    except Exception as exc:
        raise Unavailable(f"store: the e-stop latch could not be saved ({exc})") from exc


def keep_time(store: Store, t_s: float) -> None:
    """Queue the robot time for the next restart."""
    store.set_meta_nowait(CLOCK_KEY, repr(t_s))
