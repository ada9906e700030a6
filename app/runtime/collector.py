"""Python's cyclic garbage collector, run where the control loop can afford it.

The collector runs whenever allocations pass its thresholds: in the middle of a request, or
just before the loop's wake-up, which it then delays by the whole pause (a full collection
takes milliseconds for every ten thousand live objects). While the loop runs,
:class:`CollectorSchedule` leaves the cheap youngest generation to the interpreter and runs
the older ones itself, right after a control cycle, when the next wake-up is a whole tick away:
generation 1 after as many young collections as the interpreter would wait for, and a full
collection at the same pace but at most every ``full_every_s``.

The thresholds are the process's: the runtime owns the process while its loop runs, and
:meth:`give_back` restores them when the loop stops.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable

_NEVER = 1 << 30
"""A threshold the interpreter's counters do not reach: that generation waits for us."""


class CollectorSchedule:
    """Runs the collector's older generations at chosen moments (see the module text)."""

    def __init__(
        self, full_every_s: float = 5.0, monotonic: Callable[[], float] = time.monotonic
    ) -> None:
        self.full_every_s = full_every_s
        self._monotonic = monotonic
        self._saved: tuple[int, ...] | None = None
        self._young = 10
        self._old = 10
        self._last_full = monotonic()

    def take_over(self) -> None:
        """Keep automatic collection of the youngest generation only."""
        if self._saved is None:
            self._saved = gc.get_threshold()
            young, self._young, self._old = self._saved
            gc.set_threshold(young, _NEVER, _NEVER)

    def give_back(self) -> None:
        """Restore the interpreter's thresholds."""
        if self._saved is not None:
            gc.set_threshold(*self._saved)
            self._saved = None

    def after_cycle(self) -> int | None:
        """Collect what is due now; returns the generation collected, or ``None``."""
        if self._saved is None:
            return None
        _, young_runs, old_runs = gc.get_count()
        now = self._monotonic()
        if old_runs >= self._old and now - self._last_full >= self.full_every_s:
            gc.collect(2)
            self._last_full = now
            return 2
        if young_runs >= self._young:
            gc.collect(1)
            return 1
        return None
