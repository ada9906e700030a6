"""Markdown tables from ``abbra bench tsptw --json`` and ``abbra bench fleet --json``
outputs (for RESULTS.md / the README).

``abbra bench report FILE... [--plot PNG]`` reads JSON summaries (one object per file):
TSPTW ones give one table (set, reading, policy, instances, missed %, travel ratio,
decision times), fleet ones the tables of :mod:`app.bench.fleet_report` and its plot.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def set_name(summary: dict[str, Any]) -> str:
    """The instance set, guessed from the first instance's best-known/file naming."""
    return str(summary.get("set", "?"))


def row(s: dict[str, Any], label: str) -> str:
    ratio = s.get("travel_ratio_median")
    by = s.get("decision_ms_median_by_tasks", {})
    at100 = by.get("100")
    cells = [
        label,
        s["reading"],
        s["policy"]
        + (f" ({s['ortools_time_limit_s']:g} s/plan)" if "ortools_time_limit_s" in s else ""),
        str(s["instances"]),
        f"{s['missed']} / {s['tasks']}",
        f"{s['missed_pct']:.2f}",
        "n/a" if ratio is None else f"{ratio:.3f}",
        "n/a" if s.get("travel_ratio_max") is None else f"{s['travel_ratio_max']:.3f}",
        f"{s['decision_ms_median']:.3f}",
        "" if at100 is None else f"{at100:.3f}",
        f"{s['decision_ms_p99']:.1f}",
        f"{s['decision_ms_max']:.0f}",
        _cpu(s),
    ]
    return "| " + " | ".join(cells) + " |"


def _cpu(s: dict[str, Any]) -> str:
    if "decision_cpu_ms_median" not in s:
        return ""
    at100 = s.get("decision_cpu_ms_median_by_tasks", {}).get("100")
    mid = "" if at100 is None else f"{at100:.3f}"
    return f"{s['decision_cpu_ms_median']:.3f} / {mid} / {s['decision_cpu_ms_max']:.0f}"


HEADER = (
    "| set | reading | policy | instances | missed | missed % | travel ratio (median) | "
    "travel ratio (max) | decision ms (median) | median, 100 tasks | p99 ms | max ms | "
    "CPU ms median / 100 tasks / max |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def table(files: Sequence[Path]) -> str:
    lines = [HEADER]
    for f in files:
        s = json.loads(f.read_text())
        label = s.get("set") or f.stem.split("-")[0]
        lines.append(row(s, label))
    return "\n".join(lines)


def main(paths: Sequence[str], plot: str | None = None) -> int:
    """TSPTW files give the TSPTW table, ``bench fleet`` files the fleet tables (and the
    per-class plot when ``plot`` names a PNG)."""
    from app.bench import fleet_report

    files = [Path(p) for p in paths]
    loaded = [(f, json.loads(f.read_text())) for f in files]
    fleet = [s for _, s in loaded if fleet_report.is_fleet(s)]
    tsptw = [f for f, s in loaded if not fleet_report.is_fleet(s)]
    if tsptw:
        print(table(tsptw))
    if fleet:
        print(fleet_report.tables(fleet))
        if plot:
            fleet_report.plot(fleet, plot)
            print(f"plot: {plot}")
    return 0
