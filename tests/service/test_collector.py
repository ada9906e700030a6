"""The loop runs the collector's older generations itself, right after a cycle."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.runtime.collector import CollectorSchedule
from tests.service.conftest import open_service


class Clock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


@pytest.fixture
def schedule() -> Iterator[tuple[CollectorSchedule, Clock]]:
    clock = Clock()
    before = gc.get_threshold()
    s = CollectorSchedule(full_every_s=5.0, monotonic=clock)
    yield s, clock
    s.give_back()
    assert gc.get_threshold() == before


def test_taking_over_leaves_only_the_young_generation_automatic(
    schedule: tuple[CollectorSchedule, Clock],
) -> None:
    s, _ = schedule
    young = gc.get_threshold()[0]
    s.take_over()
    t0, t1, t2 = gc.get_threshold()
    assert t0 == young and t1 > 10**6 and t2 > 10**6


def test_older_generations_are_collected_when_due_and_full_ones_at_most_every_interval(
    schedule: tuple[CollectorSchedule, Clock],
) -> None:
    s, clock = schedule
    assert s.after_cycle() is None  # not taken over: never collects
    s.take_over()
    gc.collect()
    assert s.after_cycle() is None  # nothing due right after a full collection
    for _ in range(10):
        gc.collect(0)
    assert s.after_cycle() == 1
    for _ in range(10):
        gc.collect(1)
    assert s.after_cycle() is None  # a full collection is due, but the last one is too recent
    clock.t_s += 5.0
    for _ in range(10):
        gc.collect(1)
    assert s.after_cycle() == 2
    assert gc.get_count()[1:] == (0, 0)


async def test_the_running_loop_collects_after_its_cycles_and_reports_it(tmp_path: Path) -> None:
    async with open_service(tmp_path) as svc:
        rt = svc.runtime
        rt.monotonic = time.monotonic  # the real loop paces itself on the real clock
        before = gc.get_threshold()
        loop = asyncio.create_task(rt.run())
        try:
            await asyncio.wait_for(rt.next_cycle(), timeout=5.0)
            assert gc.get_threshold()[1] > 10**6  # taken over while the loop runs
            for _ in range(10):
                gc.collect(0)  # generation 1 is now due
            for _ in range(2):
                await asyncio.wait_for(rt.next_cycle(), timeout=5.0)
        finally:
            loop.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await loop
        assert gc.get_threshold() == before  # given back when the loop stops
        text = (await svc.client.get("/metrics")).text
        assert 'abbra_gc_seconds_count{generation="1"}' in text
