"""The TSPTW benchmark: run a policy over instance files and summarise the results.

:func:`make_policy` builds a fresh policy per instance by name (``abbra``, ``abbra-plus``,
``nearest``, ``edf``, ``slack``, ``ortools``); :func:`run` simulates each instance
(:func:`app.bench.sim.simulate`) and :func:`summarise` folds the per-instance results into
the JSON object of the public contract (``policy``, ``reading``, ``instances``, ``tasks``,
``missed``, ``missed_pct``, ``travel_ratio_median``, ``lateness_total``,
``decision_ms_median``, ``per_instance``) plus a few extra fields.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.bench.instances import Instance, best_known_for, instance_files, load_instance
from app.bench.sim import InstanceResult, Policy, Reading, simulate

#: Every policy ``abbra bench tsptw --policy`` takes.
POLICIES = ("abbra", "abbra-plus", "nearest", "edf", "slack", "ortools")
#: Extra policies for comparisons (not in the public list, same runner).
EXTRA_POLICIES = ("abbra-plus-arbiter", "abbra-plus-noplan", "abbra-plus-anytime", "ortools-soft")


@dataclass(frozen=True, slots=True)
class Options:
    ortools_time_limit_s: float = 1.0


def make_policy(name: str, options: Options = Options()) -> Policy:
    """A fresh policy called ``name``; raises ``ValueError`` listing the known names."""
    if name == "abbra":
        from app.bench.abbra_policy import ArbiterPolicy

        return ArbiterPolicy("paper")
    if name in ("abbra-plus", "abbra-plus-arbiter", "abbra-plus-noplan", "abbra-plus-anytime"):
        from app.bench.abbra_policy import ArbiterPolicy

        # -noplan: the look-ahead penalties without the plan (ablation); -anytime: one
        # rollout per cycle (no slow first cycle); -arbiter: the old name of abbra-plus
        return ArbiterPolicy(
            "plus",
            plan=name != "abbra-plus-noplan",
            rollouts_per_round=1 if name == "abbra-plus-anytime" else None,
            name=name,
        )
    if name in ("nearest", "edf", "slack"):
        from app.bench import policies

        cls: dict[str, Callable[[], Policy]] = {
            "nearest": policies.NearestPolicy,
            "edf": policies.EdfPolicy,
            "slack": policies.SlackPolicy,
        }
        return cls[name]()
    if name in ("ortools", "ortools-soft"):
        from app.bench.ortools_policy import OrToolsPolicy

        return OrToolsPolicy(options.ortools_time_limit_s, soft=name == "ortools-soft")
    known = ", ".join(POLICIES + EXTRA_POLICIES)
    raise ValueError(f"policy: unknown policy {name!r}; known: {known}")


def run(
    instances: Iterable[Instance],
    policy: str,
    reading: Reading | str,
    best_known: dict[str, float] | None = None,
    options: Options = Options(),
    on_result: Callable[[InstanceResult], None] | None = None,
) -> list[InstanceResult]:
    """Simulate ``policy`` on every instance (a fresh policy each), in order."""
    best_known = best_known or {}
    out: list[InstanceResult] = []
    for inst in instances:
        res = simulate(inst, make_policy(policy, options), reading)
        res.best_known = best_known.get(inst.name)
        out.append(res)
        if on_result is not None:
            on_result(res)
    return out


def load(paths: Sequence[str | Path], every: int = 1) -> list[Instance]:
    """Instances named by ``paths`` (files or folders); every ``every``-th one."""
    files = instance_files(paths)[:: max(1, every)]
    return [load_instance(f) for f in files]


def summarise(results: Sequence[InstanceResult], policy: str, reading: str) -> dict[str, Any]:
    """The public JSON summary of a run."""
    tasks = sum(r.tasks for r in results)
    missed = sum(r.missed for r in results)
    ratios = [r.travel_ratio for r in results if r.travel_ratio is not None]
    cycles = np.concatenate([np.asarray(r.decision_ms) for r in results] or [np.zeros(0)])
    cpu = np.concatenate([np.asarray(r.decision_cpu_ms) for r in results] or [np.zeros(0)])
    cpu_by_size: dict[str, list[float]] = {}
    for r in results:
        cpu_by_size.setdefault(str(r.tasks), []).extend(r.decision_cpu_ms)
    by_size: dict[str, list[float]] = {}
    for r in results:
        by_size.setdefault(str(r.tasks), []).extend(r.decision_ms)
    return {
        "policy": policy,
        "reading": reading,
        "instances": len(results),
        "tasks": tasks,
        "missed": missed,
        "missed_pct": round(100.0 * missed / tasks, 3) if tasks else 0.0,
        "travel_ratio_median": round(float(np.median(ratios)), 4) if ratios else None,
        "travel_ratio_max": round(float(np.max(ratios)), 4) if ratios else None,
        "lateness_total": round(sum(r.lateness_total for r in results), 6),
        "lateness_max": round(max((r.lateness_max for r in results), default=0.0), 6),
        "late": sum(len(r.late) for r in results),
        "instances_all_met": sum(1 for r in results if r.missed == 0),
        "decision_ms_median": round(float(np.median(cycles)), 4) if len(cycles) else 0.0,
        "decision_ms_p99": round(float(np.percentile(cycles, 99)), 4) if len(cycles) else 0.0,
        "decision_ms_max": round(float(cycles.max()), 4) if len(cycles) else 0.0,
        "decision_ms_median_by_tasks": {
            k: round(float(np.median(v)), 4) for k, v in sorted(by_size.items(), key=_num) if v
        },
        "decision_cpu_ms_median": round(float(np.median(cpu)), 4) if len(cpu) else 0.0,
        "decision_cpu_ms_p99": round(float(np.percentile(cpu, 99)), 4) if len(cpu) else 0.0,
        "decision_cpu_ms_max": round(float(cpu.max()), 4) if len(cpu) else 0.0,
        "decision_cpu_ms_median_by_tasks": {
            k: round(float(np.median(v)), 4) for k, v in sorted(cpu_by_size.items(), key=_num) if v
        },
        "cycles": len(cycles),
        "per_instance": [r.to_dict() for r in results],
    }


def _num(item: tuple[str, list[float]]) -> int:
    return int(item[0])


def bench(
    paths: Sequence[str | Path],
    policy: str,
    reading: str,
    *,
    best_known_file: str | Path | None = None,
    options: Options = Options(),
    every: int = 1,
    on_result: Callable[[InstanceResult], None] | None = None,
) -> dict[str, Any]:
    """Load, run and summarise: the whole ``abbra bench tsptw`` minus printing."""
    make_policy(policy, options)  # unknown names fail before any work
    reading = Reading(reading).value
    files = instance_files(paths)[:: max(1, every)]
    best = best_known_for(files, best_known_file)
    t0 = time.perf_counter()
    results = run((load_instance(f) for f in files), policy, reading, best, options, on_result)
    summary = summarise(results, policy, reading)
    summary["wall_s"] = round(time.perf_counter() - t0, 3)
    summary["set"] = "+".join(dict.fromkeys(f.parent.name for f in files))
    if every > 1:
        summary["every"] = every
    summary["best_known_found"] = sum(1 for r in results if r.best_known is not None)
    if policy.startswith("ortools"):
        summary["ortools_time_limit_s"] = options.ortools_time_limit_s
    return summary
