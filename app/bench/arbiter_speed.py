"""``abbra bench auction``: how long one auction round and one arbiter step take.

For each size (100, 1,000 and 10,000 bidders on one resource by default) it times, over
``--repeat`` runs, and prints the medians:

* ``auction_ms``: the reference :func:`app.arbiter.auction` over :class:`Bid` objects;
* ``vectorised_ms``: the column form (:func:`app.arbiter.auction_vectorised`) over
  :class:`BidArrays` built once, and ``ratio`` = scalar / vectorised;
* ``mutex_ms``: :meth:`Mutex.award` over the same ``Bid`` objects (validation, conversion to
  columns, the round and the result dicts);
* ``step_ms``: a full :meth:`Arbiter.step` with that many goto-like tasks that bid in
  columns (:meth:`Behavior.offer_batch`), everything included (done checks, late policy,
  the round, hooks, events, the lazily built records); the target is 10,000 under 5 ms;
* ``step_one_by_one_ms``: the same step when every behavior bids through ``offer``.

The bids are goto-like: a path distance (lower is better) and, for half of them, a
deadline with an estimate of distance / speed, so eq. 7 is exercised as well. As with
``timeit``, the garbage collector is paused while a measurement runs.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from app.arbiter import (
    Arbiter,
    Behavior,
    Bid,
    BidArrays,
    Goal,
    LatePolicy,
    Metric,
    Mutex,
    Offer,
    TimeConstraint,
    auction,
    auction_vectorised,
)
from app.arbiter.behavior import BatchOffer

DEFAULT_SIZES = (100, 1000, 10000)
TARGET_STEP_MS = 5.0
TARGET_BIDDERS = 10000
SPEED_MPS = 1.0


class BenchGoto(Behavior):
    """Go to (x, y): bids the distance from the robot (``snapshot`` = robot (x, y))."""

    def __init__(self, id: str, x_m: float, y_m: float) -> None:
        super().__init__(id, "drive", kind="goto")
        self.x_m = x_m
        self.y_m = y_m

    def offer(self, snapshot: Any, now: float) -> Offer | None:
        rx, ry = snapshot
        d = math.hypot(self.x_m - rx, self.y_m - ry)
        return Offer([Metric("distance", d)], time_left=d / SPEED_MPS)

    def command(self, snapshot: Any, now: float) -> Any:
        return (self.x_m, self.y_m)

    def done(self, snapshot: Any, now: float) -> bool:
        return False


class GotoTable:
    """Target columns shared by the :class:`BatchGoto` behaviors of one arbiter.

    The arbiter passes a group's member list unchanged between membership changes, so the
    table rebuilds its (x, y) columns only when it is handed a different list.
    """

    def __init__(self) -> None:
        self._for: Sequence[Behavior] | None = None
        self._xy: np.ndarray[Any, np.dtype[np.float64]] = np.zeros((0, 2))

    def xy_for(self, behaviors: Sequence[Behavior]) -> np.ndarray[Any, np.dtype[np.float64]]:
        if self._for is not behaviors:
            self._xy = np.array([(b.x_m, b.y_m) for b in behaviors if isinstance(b, BenchGoto)])
            self._for = behaviors
        return self._xy


class BatchGoto(BenchGoto):
    """:class:`BenchGoto` bidding in columns (its :class:`GotoTable` keeps the targets)."""

    def __init__(self, id: str, x_m: float, y_m: float, table: GotoTable) -> None:
        super().__init__(id, x_m, y_m)
        self.table = table

    @classmethod
    def offer_batch(
        cls, behaviors: Sequence[Behavior], snapshot: Any, now: float
    ) -> BatchOffer | None:
        first = behaviors[0]
        if not isinstance(first, BatchGoto):
            return None
        xy = first.table.xy_for(behaviors)
        rx, ry = snapshot
        d = np.hypot(xy[:, 0] - rx, xy[:, 1] - ry)
        return BatchOffer({"distance": d}, time_left=d / SPEED_MPS)

    @classmethod
    def done_batch(cls, behaviors: Sequence[Behavior], snapshot: Any, now: float) -> Any:
        return np.zeros(len(behaviors), dtype=bool)


def _targets(n: int, seed: int) -> np.ndarray[Any, np.dtype[np.float64]]:
    return np.random.default_rng(seed).uniform(0.0, 50.0, size=(n, 2))


def make_bids(n: int, seed: int = 0) -> list[Bid]:
    """``n`` goto-like bids seen from (0, 0); every other one has a deadline."""
    xy = _targets(n, seed)
    d = np.hypot(xy[:, 0], xy[:, 1]).tolist()
    return [
        Bid(
            f"goto-{i}",
            [Metric("distance", d[i])],
            deadline=None if i % 2 else 120.0 + i % 600,
            time_left=d[i] / SPEED_MPS,
            start=0.0,
        )
        for i in range(n)
    ]


def make_arbiter(n: int, *, batched: bool = True, seed: int = 0) -> Arbiter:
    """An arbiter with ``n`` goto tasks on one drive; every other one has a deadline."""
    arb = Arbiter(resources=("drive",))
    table = GotoTable()
    for i, (x, y) in enumerate(_targets(n, seed).tolist()):
        tc = None if i % 2 else TimeConstraint(120.0 + i % 600, late_policy=LatePolicy.ESCALATE)
        b = BatchGoto(f"goto-{i}", x, y, table) if batched else BenchGoto(f"goto-{i}", x, y)
        arb.add(Goal(f"task-{i}", [b], time=tc, start=0.0))
    arb.step((0.0, 0.0), 0.0)  # applies the adds; first-bid events happen here
    return arb


def _median_ms(fn: Callable[[int], object], repeat: int) -> tuple[float, float]:
    """Median wall and CPU (this thread) milliseconds of ``fn(k)``, the collector paused.

    On a busy machine the wall time includes waiting for a core; the CPU time does not.
    """
    wall, cpu = [], []
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        for k in range(repeat):
            c0, t0 = time.thread_time(), time.perf_counter()
            fn(k)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
    finally:
        if was_enabled:
            gc.enable()
    return statistics.median(wall) * 1000.0, statistics.median(cpu) * 1000.0


def measure(n: int, repeat: int = 20, *, one_by_one: bool = True) -> dict[str, Any]:
    """Median times (ms, wall clock; ``*_cpu_ms``: CPU) for ``n`` bidders on one resource."""
    bids = make_bids(n)
    arrays = BidArrays.from_bids(bids)
    incumbent = bids[n // 2].behavior
    mutex = Mutex("drive")
    arb = make_arbiter(n)
    timed: dict[str, Callable[[int], object]] = {
        "auction": lambda k: auction(bids, 1.0 + k, incumbent),
        "vectorised": lambda k: auction_vectorised(arrays, 1.0 + k, incumbent),
        "mutex": lambda k: mutex.award(bids, 1.0 + k),
        "step": lambda k: arb.step((0.1 * (k % 7), 0.0), 1.0 + k),
    }
    if one_by_one:
        slow = make_arbiter(n, batched=False)
        timed["step_one_by_one"] = lambda k: slow.step((0.1 * (k % 7), 0.0), 1.0 + k)
    row: dict[str, Any] = {"bidders": n}
    for name, fn in timed.items():
        reps = max(3, repeat // 4) if name == "step_one_by_one" and n >= 5000 else repeat
        wall_ms, cpu_ms = _median_ms(fn, reps)
        row[f"{name}_ms"] = round(wall_ms, 4)
        row[f"{name}_cpu_ms"] = round(cpu_ms, 4)
    v = row["vectorised_ms"]
    row["ratio"] = round(row["auction_ms"] / v, 2) if v > 0 else None
    vc = row["vectorised_cpu_ms"]
    row["ratio_cpu"] = round(row["auction_cpu_ms"] / vc, 2) if vc > 0 else None
    return row


def run(sizes: Sequence[int] = DEFAULT_SIZES, repeat: int = 20) -> dict[str, Any]:
    rows = [measure(n, repeat) for n in sizes]
    at_target = [r for r in rows if r["bidders"] == TARGET_BIDDERS]
    return {
        "bench": "auction",
        "repeat": repeat,
        "target": {"bidders": TARGET_BIDDERS, "step_ms": TARGET_STEP_MS},
        "meets_target": (at_target[0]["step_ms"] < TARGET_STEP_MS) if at_target else None,
        "results": rows,
    }


def render(result: dict[str, Any]) -> str:
    head = (
        f"{'bidders':>8} {'auction ms':>11} {'vector ms':>10} {'ratio':>7} "
        f"{'mutex ms':>9} {'step ms':>8} {'step cpu':>9} {'1-by-1 ms':>10}"
    )
    lines = [
        f"abbra bench auction (median of {result['repeat']} runs, one resource; "
        "ms of wall clock, 'step cpu' in CPU ms)",
        head,
    ]
    for r in result["results"]:
        lines.append(
            f"{r['bidders']:>8} {r['auction_ms']:>11.3f} {r['vectorised_ms']:>10.3f} "
            f"{r['ratio'] or 0:>6.1f}x {r['mutex_ms']:>9.3f} {r['step_ms']:>8.3f} "
            f"{r['step_cpu_ms']:>9.3f} {r.get('step_one_by_one_ms', float('nan')):>10.3f}"
        )
    verdict = "meets" if result["meets_target"] else "misses"
    lines.append(
        f"target: {TARGET_BIDDERS:,} bidders, full step under {TARGET_STEP_MS:g} ms median: "
        f"{verdict} it"
    )
    return "\n".join(lines)


def summary(sizes: Sequence[int] = DEFAULT_SIZES, repeat: int = 10) -> list[dict[str, Any]]:
    """Rows ``{bench, metric, value, unit, target}`` for the ``abbra bench all`` table."""
    rows: list[dict[str, Any]] = []
    for r in run(sizes, repeat)["results"]:
        n = r["bidders"]
        target = f"< {TARGET_STEP_MS:g}" if n == TARGET_BIDDERS else None
        rows.append(_row(f"step median ({n:,} bidders)", r["step_ms"], "ms", target))
        rows.append(_row(f"step median, CPU ({n:,} bidders)", r["step_cpu_ms"], "ms", None))
        rows.append(_row(f"auction() median ({n:,} bidders)", r["auction_ms"], "ms", None))
        rows.append(_row(f"vectorised median ({n:,} bidders)", r["vectorised_ms"], "ms", None))
        rows.append(_row(f"scalar/vectorised ({n:,} bidders)", r["ratio"], "x", None))
        if "step_one_by_one_ms" in r:
            label = f"step median, one-by-one offers ({n:,} bidders)"
            rows.append(_row(label, r["step_one_by_one_ms"], "ms", None))
    return rows


def _row(metric: str, value: Any, unit: str, target: str | None) -> dict[str, Any]:
    return {"bench": "auction", "metric": metric, "value": value, "unit": unit, "target": target}


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--sizes: {text!r} is not a comma list of integers"
        ) from None
    if not sizes or any(s < 1 for s in sizes):
        raise argparse.ArgumentTypeError(f"--sizes: {text!r} needs positive integers")
    return sizes


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--repeat: {text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError("--repeat: must be at least 1")
    return value


def _main(args: argparse.Namespace) -> int:
    result = run(args.sizes, args.repeat)
    print(json.dumps(result) if args.json else render(result))
    return 0


def register(bench_subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``abbra bench auction`` to the ``bench`` sub-parsers."""
    p = bench_subparsers.add_parser(
        "auction", help="median auction and arbiter step times for many bidders"
    )
    p.add_argument(
        "--sizes",
        type=_sizes,
        default=list(DEFAULT_SIZES),
        help="comma-separated bidder counts (default 100,1000,10000)",
    )
    p.add_argument("--repeat", type=_positive, default=20, help="runs per measurement")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_main)
