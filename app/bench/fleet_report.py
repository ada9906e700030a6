"""Markdown tables and a plot from ``abbra bench fleet --json`` outputs.

:func:`tables` gives one table per reading: a row per instance size and policy with missed
tasks, travel against the best-known cost and against PyVRP on the same instances (the
median of per-instance ratios, when a ``pyvrp`` file of that reading and size is among the
inputs; with the missed counts on the instances both ran), and decision time per award
(median, p99), per improvement, and the CPU time of the whole answer to a request.
:func:`plot` draws missed % and travel / best-known per Solomon class (C1 ... RC2), one
panel pair per reading, bars per policy (matplotlib, Agg backend: no display needed).
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

CLASSES = ("C1", "C2", "R1", "R2", "RC1", "RC2")
ORDER = ("abbra-fleet", "greedy-insertion", "nearest", "pyvrp")


def is_fleet(summary: dict[str, Any]) -> bool:
    return "robots_total" in summary


def _size(s: dict[str, Any]) -> str:
    sizes = sorted({str(r["tasks"]) for r in s["per_instance"]}, key=int)
    return "+".join(sizes)


def _key(s: dict[str, Any]) -> tuple[int, int, str]:
    pol = s["policy"]
    rank = ORDER.index(pol) if pol in ORDER else len(ORDER)
    return (int(_size(s).split("+")[0]), rank, pol)


def _vs(s: dict[str, Any], ref: dict[str, Any] | None) -> tuple[str, str]:
    """Against PyVRP on the instances both ran: (median travel ratio, "ours / PyVRP"
    missed)."""
    if ref is None:
        return "n/a", ""
    theirs = {r["name"]: r for r in ref["per_instance"]}
    both = [r for r in s["per_instance"] if r["name"] in theirs]
    if not both:
        return "n/a", ""
    # an instance where PyVRP drives nowhere (nothing reachable in time) has no ratio
    ratios = [
        r["travel"] / theirs[r["name"]]["travel"] for r in both if theirs[r["name"]]["travel"] > 0
    ]
    ours = sum(r["missed"] for r in both)
    them = sum(theirs[r["name"]]["missed"] for r in both)
    tasks = sum(r["tasks"] for r in both)
    ratio = f"{statistics.median(ratios):.3f}" if ratios else "n/a"
    return ratio, f"{ours} / {them} of {tasks}"


HEADER = (
    "| customers | policy | instances | missed | missed % | travel / best-known (median) | "
    "travel / PyVRP (median) | missed, this / PyVRP (same instances) | "
    "decision ms per award, median | p99 | improvement ms, median | "
    "CPU ms per request, median |"
    "\n|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def _label(s: dict[str, Any]) -> str:
    pol = str(s["policy"])
    if "pyvrp_seconds" in s:
        pol += f" ({s['pyvrp_seconds']:g} s/solve)"
    if s.get("every", 1) > 1:
        pol += f", every {s['every']}th"
    return pol


def _request_cpu(s: dict[str, Any]) -> str:
    """CPU of the whole answer to a request (awards and improvement; for PyVRP one solve,
    which is also its decision per award when an older file lacks the request figure)."""
    if s.get("requests"):
        return f"{s['request_cpu_ms_median']:.2f}"
    if s["policy"] == "pyvrp" and "decision_cpu_ms_median" in s:
        return f"{s['decision_cpu_ms_median']:.2f}"
    return ""


def tables(summaries: Sequence[dict[str, Any]]) -> str:
    out: list[str] = []
    for reading in ("offline", "online"):
        rows = sorted((s for s in summaries if s["reading"] == reading), key=_key)
        if not rows:
            continue
        refs = {_size(s): s for s in rows if s["policy"] == "pyvrp"}
        out += [f"**{reading}**", "", HEADER]
        for s in rows:
            ratio = s.get("travel_ratio_median")
            imp = s.get("improve_ms_median", 0.0)
            cells = [
                _size(s),
                _label(s),
                str(s["instances"]),
                f"{s['missed']} / {s['tasks']}",
                f"{s['missed_pct']:.2f}",
                "n/a" if ratio is None else f"{ratio:.3f}",
                *_vs(s, refs.get(_size(s))),
                f"{s['decision_ms_median']:.3f}",
                f"{s['decision_ms_p99']:.2f}",
                f"{imp:.1f}" if s.get("improvements") else "",
                _request_cpu(s),
            ]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def by_class(s: dict[str, Any]) -> dict[str, tuple[float, float | None]]:
    """``{class: (missed %, median travel / best-known)}`` over a summary's instances."""
    out: dict[str, tuple[float, float | None]] = {}
    for k in CLASSES:
        rs = [r for r in s["per_instance"] if r.get("class") == k]
        if not rs:
            continue
        tasks = sum(r["tasks"] for r in rs)
        missed = sum(r["missed"] for r in rs)
        ratios = [r["travel_ratio"] for r in rs if r.get("travel_ratio") is not None]
        out[k] = (100.0 * missed / tasks, statistics.median(ratios) if ratios else None)
    return out


def plot(summaries: Sequence[dict[str, Any]], path: Path | str) -> None:
    """Missed % and travel / best-known per class, per reading; bars per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    readings = [r for r in ("offline", "online") if any(s["reading"] == r for s in summaries)]
    fig, axes = plt.subplots(2, len(readings), figsize=(6.5 * len(readings), 7), squeeze=False)
    for col, reading in enumerate(readings):
        merged: dict[str, list[dict[str, Any]]] = {}
        for s in summaries:
            if s["reading"] == reading:
                merged.setdefault(s["policy"], []).extend(s["per_instance"])
        pols = sorted(merged, key=lambda p: ORDER.index(p) if p in ORDER else len(ORDER))
        width = 0.8 / max(1, len(pols))
        for i, pol in enumerate(pols):
            stats = by_class({"per_instance": merged[pol]})
            xs = [j + (i - (len(pols) - 1) / 2) * width for j, k in enumerate(CLASSES)]
            miss = [stats.get(k, (0.0, None))[0] for k in CLASSES]
            ratio = [stats.get(k, (0.0, None))[1] or 0.0 for k in CLASSES]
            axes[0][col].bar(xs, miss, width, label=pol)
            axes[1][col].bar(xs, ratio, width, label=pol)
        for row, ylabel in ((0, "missed %"), (1, "travel / best-known (median)")):
            ax = axes[row][col]
            ax.set_xticks(range(len(CLASSES)), CLASSES)
            ax.set_ylabel(ylabel)
            ax.grid(axis="y", alpha=0.3)
        axes[1][col].axhline(1.0, color="black", linewidth=0.8)
        axes[0][col].set_title(f"{reading} reading (Solomon 25 + 50 + 100)")
        axes[0][col].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
