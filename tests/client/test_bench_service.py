"""The service benchmark's pieces: Prometheus histograms, task bodies, options, one tiny run."""

from __future__ import annotations

import argparse
import json
import math

import pytest
from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest

from app.bench import service_load
from app.bench.service_rig import LoadConfig, task_bodies
from app.client.metrics import parse


def _exposition(cycle_s: list[float], jitter_s: list[float], overruns: int) -> str:
    registry = CollectorRegistry()
    cycle = Histogram("abbra_cycle_seconds", "c", buckets=(0.001, 0.005, 0.01), registry=registry)
    jitter = Histogram(
        "abbra_loop_jitter_seconds", "j", buckets=(0.001, 0.005, 0.01), registry=registry
    )
    Counter("abbra_loop_overruns", "o", registry=registry).inc(overruns)
    Counter("abbra_stream_dropped", "d", registry=registry)
    for value in cycle_s:
        cycle.observe(value)
    for value in jitter_s:
        jitter.observe(value)
    return generate_latest(registry).decode()


def test_histogram_quantiles_interpolate_inside_buckets_and_share_above_is_exact() -> None:
    text = _exposition([0.0005] * 90 + [0.003] * 8 + [0.02] * 2, [], 0)
    cycle = parse(text).histograms["abbra_cycle_seconds"]
    assert cycle.total == 100 and math.isclose(cycle.quantile(0.5), 0.001 * 50 / 90)
    assert math.isclose(cycle.quantile(0.95), 0.001 + 0.004 * 5 / 8)
    assert cycle.quantile(0.995) == 0.01  # beyond the last finite bound: that bound
    assert cycle.share_above(0.005) == pytest.approx(0.02)
    with pytest.raises(ValueError, match="bound"):
        cycle.share_above(0.004)


def test_a_phase_sees_only_the_cycles_between_its_two_readings() -> None:
    before = _exposition([0.0005] * 10, [0.02] * 10, overruns=3)
    after = _exposition([0.0005] * 10 + [0.003] * 100, [0.02] * 10 + [0.0005] * 100, overruns=4)
    figures = service_load._loop_figures(before, after, seconds=5.0)
    assert figures["cycles"] == 100 and figures["overruns"] == 1
    assert 1.0 < figures["cycle_ms_p50"] < 5.0
    assert figures["jitter_over_5ms_pct"] == 0.0 and figures["jitter_ms_p99"] < 1.0
    with pytest.raises(ValueError, match="buckets differ"):
        _ = (
            parse(after).histograms["abbra_cycle_seconds"]
            - parse(_exposition([], [], 0).replace('le="0.01"', 'le="0.02"')).histograms[
                "abbra_cycle_seconds"
            ]
        )


def test_bench_tasks_stay_clear_of_the_walls_and_are_seeded() -> None:
    world = {"size": [20.0, 15.0], "walls": [[8.0, 0.0, 8.0, 15.0]]}
    config = LoadConfig(targets=30, seed=3)
    bodies = task_bodies(world, config, 60)
    assert bodies == task_bodies(world, config, 60)
    points = {(b["target"]["x"], b["target"]["y"]) for b in bodies}
    assert len(points) == 30
    assert all(abs(x - 8.0) >= 0.8 and 1 <= x <= 19 and 1 <= y <= 14 for x, y in points)
    assert {b["constraint"] for b in bodies} == {"critical", "preferred"}


def _parsed(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    service_load.register(parser.add_subparsers(dest="bench", required=True))
    return parser.parse_args(["service", *argv])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--phases", "idle,boom"], "--phases: unknown"),
        (["--posts", "0"], "--posts: must be positive"),
        (["--ws-clients", "-1"], "--ws-clients: must be positive"),
        (["--window", "nan"], "--window: must be a positive number"),
        (["--keep-active", "-2"], "--keep-active: must be 0 or more"),
    ],
)
def test_bad_bench_options_name_the_option(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = _parsed(*argv)
    assert args.func(args) == 2
    assert message in capsys.readouterr().err


def test_a_tiny_run_against_a_real_server_reports_every_phase(
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = _parsed(
        "--posts", "30", "--clients", "3", "--ws-clients", "3", "--window", "0.5",
        "--keep-active", "5", "--batches", "3", "--batch-size", "20", "--json",
    )  # fmt: skip
    assert args.func(args) == 0
    result = json.loads(capsys.readouterr().out)
    names = [p["name"] for p in result["phases"]]
    assert names == ["idle", "ws50", "load", "load+ws50", "batch"]
    [batch] = result["batches"]
    assert batch["accepted"] == 60 and batch["statuses"] == {"201": 3} and batch["per_s"] > 0
    assert all(p["cycles"] > 0 for p in result["phases"])
    loads = result["submissions"]
    assert [s["accepted"] for s in loads] == [30, 30] and all(s["per_s"] > 0 for s in loads)
    ws = [p for p in result["phases"] if p["name"] in ("ws50", "load+ws50")]
    assert all(p["ws_clients"] == 3 and p["ws_failures"] == 0 for p in ws)
    assert "jitter p99" in service_load.render(result)
