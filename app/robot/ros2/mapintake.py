"""`MapIntake`: which of the maps the robot publishes become the world map, and when.

The driver hands it every ``map`` sample it takes (:meth:`MapIntake.offer`) and asks once a
cycle (:meth:`MapIntake.step`); it keeps the newest map not seen yet (a latched publisher's
map reaches both of the driver's readers: once as history, once live), converts it off the
control loop (a worker thread waiting on a spawned builder process, see
:func:`~app.robot.ros2.mapmsg.world_map_of`), one at a time and at most one per
``interval_s``: a SLAM node republishes its map every few seconds, and each version is a
new planning grid. :meth:`MapIntake.current` is the newest converted map.
"""

from __future__ import annotations

import logging
import multiprocessing
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from app.robot.driver import WorldMap
from app.robot.ros2.mapmsg import world_map_of
from app.robot.ros2.messages import OccupancyGrid

log = logging.getLogger(__name__)


class MapIntake:
    def __init__(
        self,
        interval_s: float,
        inflate_m: float,
        resolution_m: float | None = None,
        source: str = "ROS map",
    ) -> None:
        self.interval_s = interval_s
        self.inflate_m = inflate_m
        self.resolution_m = resolution_m
        self.source = source
        self.received = 0
        """Distinct maps received."""
        self.errors = 0
        self.last_error: str | None = None
        self._current: WorldMap | None = None
        self._pending: OccupancyGrid | None = None
        self._pending_ts = 0
        self._seen: deque[tuple[int, int]] = deque(maxlen=8)
        self._job: Future[WorldMap] | None = None
        self._started_s: float | None = None
        self._versions = 0
        self._pool: ThreadPoolExecutor | None = None
        self._builder: ProcessPoolExecutor | None = None

    def offer(self, samples: list[Any]) -> None:
        """Maps just taken (with their ``sample_info``), any reader, any order."""
        for sample in samples:
            info = sample.sample_info
            key = (info.publication_handle, info.source_timestamp)
            if key in self._seen:
                continue
            self._seen.append(key)
            self.received += 1
            if self._pending is None or key[1] >= self._pending_ts:
                self._pending, self._pending_ts = sample, key[1]

    def step(self, now_s: float) -> None:
        """Start converting the pending map if the last one is done and the interval passed."""
        grid = self._pending
        if grid is None or (self._job is not None and not self._job.done()):
            return
        if self._started_s is not None and now_s - self._started_s < self.interval_s:
            return
        self.current()  # collect the finished job first
        self._pending, self._started_s = None, now_s
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ros2-map")
            spawn = multiprocessing.get_context("spawn")  # no fork of a threaded service
            self._builder = ProcessPoolExecutor(max_workers=1, mp_context=spawn)
        self._versions += 1
        self._job = self._pool.submit(
            world_map_of,
            grid,
            self._versions,
            inflate_m=self.inflate_m,
            resolution_m=self.resolution_m,
            source=self.source,
            builder=self._builder,
        )

    def current(self) -> WorldMap | None:
        """The newest converted map (``None`` until one is ready). Cheap."""
        job = self._job
        if job is not None and job.done():
            self._job = None
            try:
                self._current = job.result()
            except Exception as exc:  # a malformed grid: keep the map we had
                self.errors += 1
                self.last_error = f"map: {exc}"
                log.warning("ROS 2 driver: map ignored: %s", exc)
        return self._current

    def close(self) -> None:
        for pool in (self._pool, self._builder):
            if pool is not None:
                pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._builder = None
