"""``abbra bench all``: every benchmark in one table, in under 10 minutes.

Rows have the shape the other benchmark modules use, ``{bench, metric, value, unit,
target}``:

* TSPTW decision quality: each policy on each instance set and reading, as
  ``missed % / travel ratio (median) / decision ms (median)`` on representative subsets
  (:func:`plan`; the row says which). A time budget skips what would not fit (the row
  says so). The full tables come from ``abbra bench tsptw`` (see app/bench/RESULTS.md).
* ``app.bench.arbiter_speed.summary()`` (auction and step times), ``app.bench.service_load.
  summary()`` (HTTP submissions, loop jitter), ``app.robot.sim.measure_speedup()``.

Those modules are imported lazily; one that fails reports "failed: ..." in its row and the
others still run.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The TSPTW part stops starting new runs after this many seconds.
TSPTW_BUDGET_S = 300.0
SETS = ("Dumas", "GendreauDumasExtended", "OhlmannThomas")
CHEAP = ("abbra", "abbra-plus", "nearest", "edf", "slack")
Row = dict[str, Any]


@dataclass(frozen=True, slots=True)
class Job:
    set_name: str
    reading: str
    policy: str
    every: int
    time_limit_s: float = 1.0


def default_data_dir() -> Path:
    here = Path(__file__).resolve()
    for base in (Path.cwd(), *here.parents):
        cand = base.parent / "shared" / "data" / "tsptw"
        if cand.is_dir():
            return cand
        cand = base / "data" / "tsptw"
        if cand.is_dir():
            return cand
    return Path("../shared/data/tsptw")


def plan(quick: bool) -> list[Job]:
    """The TSPTW runs of ``bench all``, Dumas offline first (the key table).

    Representative subsets keep the whole command under 10 minutes on 2 cores: every 3rd
    instance of Dumas and Gendreau-Dumas (every size and window width stays in), every
    5th of Ohlmann-Thomas; OR-Tools every 9th at 0.5 s per plan offline and, online, every
    27th Dumas instance at 0.05 s per plan (it re-plans on every request). ``--quick``
    takes every 9th (OR-Tools every 27th) instead.
    """
    cheap_every = {"Dumas": 3, "GendreauDumasExtended": 3, "OhlmannThomas": 5}
    jobs: list[Job] = []
    for reading in ("offline", "online"):
        for s in SETS:
            every = 9 if quick else cheap_every[s]
            if quick and s == "OhlmannThomas":
                every = 25
            for p in CHEAP:
                jobs.append(Job(s, reading, p, every))
            if reading == "offline":
                jobs.append(Job(s, reading, "ortools", 27 if quick else 9, 0.5))
            elif s == "Dumas":
                jobs.append(Job(s, reading, "ortools", 27, 0.05))
    return jobs


def tsptw_rows(data: Path, quick: bool, log: Callable[[str], None]) -> list[Row]:
    from app.bench.tsptw import Options, bench

    rows: list[Row] = []
    t0 = time.perf_counter()
    for job in plan(quick):
        folder = data / job.set_name
        name = f"tsptw {job.set_name} {job.reading}"
        subset = "" if job.every == 1 else f", every {_nth(job.every)} instance"
        if job.policy == "ortools":
            subset += f", {job.time_limit_s:g} s/plan"
        metric = f"{job.policy}: missed % / travel ratio / decision ms"
        if not folder.is_dir():
            rows.append(_row(name, metric, "not available (no data)", "", None))
            continue
        if time.perf_counter() - t0 > TSPTW_BUDGET_S:
            rows.append(_row(name, metric, "skipped (time budget)", "", None))
            continue
        s = bench(
            [folder],
            job.policy,
            job.reading,
            options=Options(ortools_time_limit_s=job.time_limit_s),
            every=job.every,
        )
        ratio = s["travel_ratio_median"]
        value = (
            f"{s['missed_pct']:.2f} / {'n/a' if ratio is None else f'{ratio:.3f}'} / "
            f"{s['decision_ms_median']:.3f}"
        )
        target = None
        if job.set_name == "Dumas" and job.reading == "offline" and job.policy == "abbra-plus":
            target = "< 1 / <= 1.10 / < 1"
        rows.append(
            _row(f"{name} ({s['instances']} inst{subset})", metric, value, "% / x / ms", target)
        )
        rows[-1]["summary"] = {k: v for k, v in s.items() if k != "per_instance"}
        log(f"  {rows[-1]['bench']}: {job.policy} {value}  ({s['wall_s']:.0f} s)")
    return rows


def other_rows(log: Callable[[str], None]) -> list[Row]:
    rows: list[Row] = []
    for module_name, label in (
        ("app.bench.arbiter_speed", "auction"),
        ("app.bench.service_load", "service"),
    ):
        log(f"  {label} ...")
        try:
            got = importlib.import_module(module_name).summary()
        except Exception as exc:  # one broken benchmark must not hide the others
            rows.append(_row(label, f"{module_name}.summary()", f"failed: {exc}", "", None))
            continue
        rows.extend(_rows_of(label, got))
    log("  sim ...")
    try:
        from app.robot.sim import measure_speedup

        rows.append(_row("sim", "speed-up over real time", measure_speedup(), "x", None))
    except Exception as exc:
        rows.append(_row("sim", "speed-up over real time", f"failed: {exc}", "", None))
    return rows


def _rows_of(label: str, got: Any) -> list[Row]:
    if isinstance(got, list):
        return [r if isinstance(r, dict) else _row(label, "", r, "", None) for r in got]
    if isinstance(got, dict):
        return [_row(label, str(k), v, "", None) for k, v in got.items()]
    return [_row(label, "summary", got, "", None)]


def _nth(k: int) -> str:
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def _row(bench: str, metric: str, value: Any, unit: str, target: str | None) -> Row:
    return {"bench": bench, "metric": metric, "value": value, "unit": unit, "target": target}


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:,.0f}"
    return str(v)


def table(rows: list[Row]) -> str:
    """One Markdown table of every row."""
    head = ["bench", "metric", "value", "unit", "target"]
    body = [[_fmt(r.get(h)) if r.get(h) is not None else "" for h in head] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["| " + " | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)) + " |"]
    lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for b in body:
        lines.append("| " + " | ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) + " |")
    return "\n".join(lines)


def run_all(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    data = Path(args.data) if args.data else default_data_dir()

    def log(msg: str) -> None:
        if not args.json:
            print(msg, flush=True)

    log(f"TSPTW ({data}) ...")
    rows = tsptw_rows(data, args.quick, log)
    rows.extend(other_rows(log))
    wall = time.perf_counter() - t0
    if args.out:
        Path(args.out).write_text(json.dumps({"rows": rows, "wall_s": wall}, default=str) + "\n")
    if args.json:
        print(json.dumps({"rows": rows, "wall_s": round(wall, 1)}, default=str))
    else:
        print()
        print(table(rows))
        print(f"\nabbra bench all: {wall:.0f} s on this machine (shared, 2 cores: noisy)")
    return 0
