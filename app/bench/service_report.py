"""The report of ``abbra bench service``: the human table and the targets it is read against.

Targets (issue 11): single-task POSTs at least 400/s through the plain routes, at least 5,000
tasks/s through ``POST /api/v1/tasks:batch``, loop jitter p99 under 2 ms in every phase.
"""

from __future__ import annotations

import asyncio
from typing import Any

JITTER_TARGET_S = 0.002
SUBMIT_TARGET_PER_S = 400.0
BATCH_TARGET_PER_S = 5000.0


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    return f"{value:.2f}" if isinstance(value, float) else str(value)


def render(result: dict[str, Any]) -> str:
    """The human table."""
    config, box = result["config"], result["machine"]
    lines = [
        f"ABBRA service benchmark: sim driver, {config['rate_hz']:g} Hz loop, "
        f"{box['cpus']} CPUs, load avg {' '.join(map(str, box['load_avg']))}",
        f"({result['note']})",
        "",
        "submissions (POST /api/v1/tasks and /api/v1/tasks:batch, closed loop):",
    ]
    for sub in result["submissions"]:
        target = f" (target {SUBMIT_TARGET_PER_S:.0f}/s)" if sub["phase"] == "load" else ""
        lines.append(
            f"  {sub['phase']:<10} {sub['accepted']}/{sub['posts']} accepted over {sub['clients']} "
            f"{config['client']} connections in {sub['wall_s']:.2f} s = {sub['per_s']:.0f}/s"
            f"{target}; latency p50 {_cell(sub['latency_ms_p50'])} ms, "
            f"p99 {_cell(sub['latency_ms_p99'])} ms; {sub['cancels']} cancels; server CPU "
            f"{_cell(sub['server_cpu_ms_per_request'])} ms per request (loop included); "
            f"statuses {sub['statuses']}"
        )
    columns = [
        ("phase", "name"),
        ("s", "seconds"),
        ("cycles", "cycles"),
        ("cycle p50 ms", "cycle_ms_p50"),
        ("cycle p99 ms", "cycle_ms_p99"),
        ("jitter p50 ms", "jitter_ms_p50"),
        ("jitter p99 ms", "jitter_ms_p99"),
        ("late>2ms %", "jitter_over_2ms_pct"),
        ("late>5ms %", "jitter_over_5ms_pct"),
        ("overruns", "overruns"),
        ("active", "active_tasks"),
        ("server cpu %", "server_cpu_pct"),
        ("bench cpu %", "bench_cpu_pct"),
        ("ws msg/s", "ws_msgs_per_client_s"),
        ("dropped", "stream_dropped"),
    ]
    for sub in result.get("batches", []):
        lines.append(
            f"  batch      {sub['accepted']} tasks in {sub['batches']} batches of "
            f"{sub['batch_size']} over {sub['clients']} connections in {sub['wall_s']:.2f} s = "
            f"{sub['per_s']:.0f} tasks/s (target {BATCH_TARGET_PER_S:.0f}/s); latency p50 "
            f"{_cell(sub['latency_ms_p50'])} ms, p99 {_cell(sub['latency_ms_p99'])} ms per "
            f"batch; statuses {sub['statuses']}"
        )
    rows = [[title for title, _ in columns]]
    rows += [[_cell(p.get(key)) for _, key in columns] for p in result["phases"]]
    widths = [max(len(r[i]) for r in rows) for i in range(len(columns))]
    lines += ["", "loop (from /metrics histograms, per phase):"]
    lines += ["  " + "  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    ok = result["targets"]
    verdicts = ", ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in ok["jitter_ok"].items())
    batch = ok.get("batch_ok")
    batch_verdict = "-" if batch is None else ("ok" if batch else "MISSED")
    lines += [
        "",
        f"targets: submissions >= {SUBMIT_TARGET_PER_S:.0f}/s "
        f"{'ok' if ok['submissions_ok'] else 'MISSED'}; batched >= {BATCH_TARGET_PER_S:.0f} "
        f"tasks/s {batch_verdict}; jitter p99 < {JITTER_TARGET_S * 1000:.0f} ms: {verdicts}",
        "(quantiles interpolated in histogram buckets; the late>N ms shares are exact)",
    ]
    return "\n".join(lines)


_METRIC_NAMES = {
    "cycle_ms_p50": "cycle p50",
    "cycle_ms_p99": "cycle p99",
    "jitter_ms_p99": "jitter p99",
    "jitter_over_5ms_pct": "wake-ups > 5 ms late",
    "jitter_over_2ms_pct": "wake-ups > 2 ms late",
}


def summary(**overrides: Any) -> list[dict[str, Any]]:
    """A short run (4,000 POSTs, 5 s windows) as rows ``{bench, metric, value, unit, target}``."""
    from app.bench.service_load import run
    from app.bench.service_rig import LoadConfig

    config = LoadConfig(**{"posts": 4000, "window_s": 5.0, "load_max_s": 20.0, **overrides})
    result = asyncio.run(run(config))
    rows: list[dict[str, Any]] = []
    for sub in result["submissions"]:
        rows.append(
            {
                "bench": "service",
                "metric": f"submissions/s ({sub['phase']}, {sub['clients']} clients)",
                "value": sub["per_s"],
                "unit": "1/s",
                # the target is the HTTP path's; with 50 stream clients the phase measures
                # the fan-out's cost (three task messages per submission to every client)
                "target": f">= {SUBMIT_TARGET_PER_S:.0f}" if sub["phase"] == "load" else None,
            }
        )
    for sub in result["batches"]:
        rows.append(
            {
                "bench": "service",
                "metric": f"batched tasks/s ({sub['batch_size']} per request)",
                "value": sub["per_s"],
                "unit": "1/s",
                "target": f">= {BATCH_TARGET_PER_S:.0f}",
            }
        )
    for phase in result["phases"]:
        for key, unit, target in (
            ("cycle_ms_p50", "ms", None),
            ("cycle_ms_p99", "ms", None),
            ("jitter_ms_p99", "ms", "< 2"),
            ("jitter_over_2ms_pct", "%", "< 1"),
        ):
            rows.append(
                {
                    "bench": "service",
                    "metric": f"loop {_METRIC_NAMES[key]} ({phase['name']})",
                    "value": phase[key],
                    "unit": unit,
                    "target": target,
                }
            )
    return rows
