"""Plain-text renderings of tasks and stream messages for the ``abbra`` verbs.

Pure functions from the service's JSON to one line of text each, so what a person sees in
``abbra task list`` and ``abbra watch`` is tested by value. Missing fields render as ``-``:
the service may add fields and may omit optional ones, and a display must never crash on it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

Json = Mapping[str, Any]


def _num(value: Any, fmt: str = ".2f") -> str:
    return format(value, fmt) if isinstance(value, int | float) else "-"


def _short_time(iso: Any) -> str:
    """``2026-12-14T17:03:12.123456+00:00`` -> ``17:03:12`` (the date rarely matters here)."""
    if not isinstance(iso, str) or "T" not in iso:
        return "-"
    return iso.split("T", 1)[1][:8]


def estimate_text(task: Json) -> str:
    estimate = task.get("estimate") or {}
    if not isinstance(estimate, Mapping):
        return "-"
    left = estimate.get("time_left_s")
    feasible = estimate.get("feasible")
    if left is None:  # the place is unknown (an object not seen yet): no made-up number
        return "unknown"
    words = [f"~{_num(left, '.1f')} s"]
    if feasible is True:
        words.append("feasible")
    elif feasible is False:
        words.append("NOT feasible")
    return " ".join(words)


def task_line(task: Json) -> str:
    """One task in one line: id, kind, status, label, deadline, estimate, lateness."""
    where = ""
    target = task.get("target")
    if isinstance(target, Mapping):
        where = f" at ({_num(target.get('x'))}, {_num(target.get('y'))})"
    elif task.get("object"):
        where = f" {task['object']}"
    deadline = ""
    if task.get("deadline_at"):
        deadline = f"  due {_short_time(task['deadline_at'])} ({task.get('constraint') or '-'})"
    late = "  LATE" if task.get("late") else ""
    error = f"  error: {task['error']}" if task.get("error") else ""
    return (
        f"{task.get('id', '-')}  {task.get('kind', '-'):<5}  {task.get('status', '-'):<9}  "
        f"{task.get('label') or '-'}{where}{deadline}  est {estimate_text(task)}{late}{error}"
    )


def task_table(tasks: Sequence[Json]) -> str:
    """Tasks as an aligned table with a header (or a note when there are none)."""
    if not tasks:
        return "no tasks"
    rows = [("ID", "KIND", "STATUS", "LABEL", "DEADLINE", "ESTIMATE", "LATE")]
    for task in tasks:
        deadline = _short_time(task.get("deadline_at"))
        if deadline != "-":
            deadline += f" {task.get('constraint') or ''}".rstrip()
        rows.append(
            (
                str(task.get("id", "-")),
                str(task.get("kind", "-")),
                str(task.get("status", "-")),
                str(task.get("label") or "-"),
                deadline,
                estimate_text(task),
                "yes" if task.get("late") else "",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
        for row in rows
    )


def _auction_text(resource: str, auction: Any) -> str:
    if not isinstance(auction, Mapping):
        return f"{resource}: -"
    bids = auction.get("bids") or []
    winner = auction.get("winner")
    if winner is None:
        return f"{resource}: none ({len(bids)} bids)"
    label = auction.get("winner_label")
    named = f" [{label}]" if label else ""
    return f"{resource}: {winner}{named} ({len(bids)} bids)"


def _resources_text(resources: Any) -> str:
    if not isinstance(resources, Mapping):
        return "-"
    parts = []
    for name, holder in sorted(resources.items()):
        if isinstance(holder, Mapping):
            parts.append(f"{name}={holder.get('behavior') or holder.get('task') or '?'}")
        else:
            parts.append(f"{name}=-")
    return " ".join(parts) or "-"


def _robot_text(robot: Json) -> str:
    pose = robot.get("pose") or {}
    velocity = robot.get("velocity") or {}
    return (
        f"{robot.get('mode', '-')} pose=({_num(pose.get('x'))}, {_num(pose.get('y'))}, "
        f"{_num(pose.get('heading'))}) v={_num(velocity.get('linear'))} m/s "
        f"{_resources_text(robot.get('resources'))}"
    )


def message_line(message: Json) -> str:
    """One stream message as one line, ``t=<robot s> <type> <what changed>``."""
    kind = str(message.get("type", "?"))
    t = message.get("t")
    t_text = f"{t:8.2f}" if isinstance(t, int | float) else f"{'-':>8}"
    head = f"t={t_text} {kind:<8}"
    if kind == "auction":
        auctions = message.get("auctions") or {}
        body = "; ".join(_auction_text(r, a) for r, a in sorted(auctions.items())) or "-"
    elif kind == "task":
        event = message.get("event") or {}
        task = message.get("task") or {}
        detail = event.get("detail")
        detail_text = f" ({detail})" if detail else ""
        body = f"{event.get('kind', '-')}{detail_text}: {task_line(task)}"
    elif kind == "robot":
        body = _robot_text(message)
    elif kind == "metrics":
        body = (
            f"cycle p50 {_num(message.get('cycle_ms_p50'))} ms, "
            f"p99 {_num(message.get('cycle_ms_p99'))} ms, "
            f"jitter p99 {_num(message.get('jitter_ms_p99'))} ms, "
            f"overruns {message.get('overruns', '-')}, cycles {message.get('cycles', '-')}"
        )
    elif kind == "snapshot":
        tasks = message.get("tasks") or []
        robot = message.get("robot") or {}
        body = f"{len(tasks)} tasks; robot {_robot_text(robot)}"
    else:
        rest = {k: v for k, v in message.items() if k not in ("type", "t")}
        body = json.dumps(rest, separators=(",", ":"))[:300]
    return f"{head} {body}"
