"""The paper's two kinds of figures for a scenario run, drawn with matplotlib (Agg backend).

* :func:`plot_trajectory` — the world (walls), the goals with their labels, the objects, the
  robot's path coloured by time, where each task completed and the start pose.
* :func:`plot_winners` — for each resource, which behavior won the auction over time, one row
  per behavior, like the paper's "winners of the auction over time" plots.

Rendering lives here only; the runner produces plain data.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from app.scenarios.runner import RunResult

_COLORS = {
    "green": "#2ca02c",
    "red": "#d62728",
    "blue": "#1f77b4",
    "yellow": "#e6c200",
    "orange": "#ff7f0e",
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_trajectory(result: RunResult, path: Path) -> None:
    plt = _pyplot()
    s = result.scenario
    w, h = s.size_m
    x0_m, y0_m = s.origin_m
    fig_w = 9.0
    fig, ax = plt.subplots(figsize=(fig_w, max(4.0, fig_w * h / w * 0.9 + 0.8)))
    ax.add_patch(plt.Rectangle((x0_m, y0_m), w, h, fill=False, lw=2.5, ec="black"))
    if s.occupancy is not None:  # a map file: its cells as a grey image
        extent = (x0_m, x0_m + w, y0_m, y0_m + h)
        ax.imshow(s.occupancy.grey(), cmap="gray", vmin=0, vmax=255, extent=extent, zorder=0)
    for x0, y0, x1, y1 in s.walls:
        ax.plot([x0, x1], [y0, y1], color="black", lw=3.5, solid_capstyle="butt")
    if result.trail:
        ts = [p[0] for p in result.trail]
        xs = [p[1] for p in result.trail]
        ys = [p[2] for p in result.trail]
        ax.plot(xs, ys, color="0.6", lw=1.0, zorder=2)
        sc = ax.scatter(xs, ys, c=ts, cmap="viridis", s=5, zorder=3)
        fig.colorbar(sc, ax=ax, label="time (s)", fraction=0.035, pad=0.02)
        ax.plot(xs[0], ys[0], marker="o", ms=11, mfc="white", mec="black", zorder=5)
        ax.annotate("start", (xs[0], ys[0]), xytext=(6, -14), textcoords="offset points")
    for o in s.objects:
        c = _COLORS.get(o.color, o.color)
        ax.plot(*o.position, marker="o", ms=14, color=c, mec="black", zorder=4)
        ax.annotate(f"{o.name} (object)", o.position, xytext=(8, 8),
                    textcoords="offset points", fontsize=9, color="0.2")  # fmt: skip
    trail = result.trail
    for t in result.tasks:
        if t.target is None:
            continue
        c = _COLORS.get(t.label, "#9467bd")
        ax.plot(*t.target, marker="*", ms=18, color=c, mec="black", zorder=4)
        status = t.status if t.status != "completed" else f"{t.completed_t:.0f} s"
        right = t.target[0] > x0_m + 0.85 * w
        ax.annotate(f"{t.label} ({status})", t.target, xytext=(-9 if right else 9, -4),
                    textcoords="offset points", fontsize=10, weight="bold",
                    ha="right" if right else "left")  # fmt: skip
    for t in result.tasks:
        if t.completed_t is None or not trail:
            continue
        near = min(trail, key=lambda p: abs(p[0] - t.completed_t))  # type: ignore[operator]
        ax.plot(near[1], near[2], marker="x", ms=9, mew=2, color="black", zorder=6)
    ax.set_xlim(x0_m - 0.5, x0_m + w + 0.5)
    ax.set_ylim(y0_m - 0.5, y0_m + h + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    order = ", ".join(result.order) or "none"
    ax.set_title(f"{s.name}: robot trajectory (order: {order}; x = task completed)")
    ax.grid(alpha=0.25)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_winners(result: RunResult, path: Path) -> None:
    plt = _pyplot()
    resources = [r for r, ch in result.winners.items() if any(x[1] for x in ch)]
    if not resources:
        resources = list(result.winners) or ["drive"]
    end = max(result.sim_time_s, 1.0)
    rows_per = {r: _rows(result.winners.get(r, [])) for r in resources}
    heights = [max(1, len(rows_per[r])) for r in resources]
    fig, axes = plt.subplots(
        len(resources), 1, figsize=(10, 1.2 + 0.42 * sum(heights) + 0.6 * len(resources)),
        sharex=True, squeeze=False, gridspec_kw={"height_ratios": heights},
    )  # fmt: skip
    for ax, res in zip(axes[:, 0], resources, strict=True):
        changes = result.winners.get(res, [])
        rows = rows_per[res]
        index = {name: i for i, name in enumerate(rows)}
        for i, (t0, who) in enumerate(changes):
            t1 = changes[i + 1][0] if i + 1 < len(changes) else end
            if who is None:
                continue
            y = index[who]
            ax.plot([t0, t1], [y, y], lw=7, solid_capstyle="butt", color=f"C{y % 10}")
        for i in range(1, len(changes)):
            a, b = changes[i - 1][1], changes[i][1]
            if a is not None and b is not None:
                ax.plot([changes[i][0]] * 2, [index[a], index[b]], color="0.5", lw=0.8)
        ax.set_yticks(range(len(rows)))
        ax.set_yticklabels(rows)
        ax.set_ylim(-0.6, len(rows) - 0.4)
        ax.set_ylabel(res, rotation=0, ha="right", va="center", weight="bold")
        ax.grid(axis="x", alpha=0.3)
        for t in result.tasks:
            if t.completed_t is not None:
                ax.axvline(t.completed_t, color="0.75", lw=0.8, ls="--")
        main = res == "drive" or len(resources) == 1
        requests = _marks([(t.requested_t, t.label) for t in result.tasks if t.requested_t])
        deadlines = _marks([(t.deadline_t, t.label) for t in result.tasks if t.deadline_t])
        for when, names in requests:
            ax.axvline(when, color="tab:blue", lw=1.0, ls=":")
            if main:
                ax.annotate(f" {names} requested", (when, len(rows) - 0.45), fontsize=8,
                            color="tab:blue", ha="left", va="top")  # fmt: skip
        for when, names in deadlines:
            if when > end:
                continue
            ax.axvline(when, color="tab:red", lw=1.0, ls=":")
            if main:
                ax.annotate(f" {names} deadline", (when, -0.55), fontsize=8, color="tab:red",
                            ha="left", va="bottom")  # fmt: skip
        sw = max(0, len(changes) - 1)
        ax.set_title(f"{res}: {sw} switches", fontsize=9, loc="right")
    axes[-1, 0].set_xlabel(
        "time (s)   (grey dashed: a task completed; dotted: requested / deadline)"
    )
    axes[-1, 0].set_xlim(0, end)
    fig.suptitle(f"{result.scenario.name}: winners of the auction over time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _marks(items: list[tuple[float | None, str]]) -> list[tuple[float, str]]:
    """Times with the labels of the tasks marked there, equal times merged."""
    merged: dict[float, list[str]] = {}
    for when, label in items:
        if when is not None and when > 0:
            merged.setdefault(round(when, 3), []).append(label)
    return [(when, ", ".join(names)) for when, names in sorted(merged.items())]


def _rows(changes: list[tuple[float, str | None]]) -> list[str]:
    rows: list[str] = []
    for _, who in changes:
        if who is not None and who not in rows:
            rows.append(who)
    return rows
