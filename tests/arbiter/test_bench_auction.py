"""``abbra bench auction`` parses its options and prints numbers (no timing assertions)."""

from __future__ import annotations

import argparse
import json

import pytest

from app.bench import arbiter_speed


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="abbra bench")
    arbiter_speed.register(p.add_subparsers())
    return p


def test_bench_auction_json_has_one_row_per_size(capsys: pytest.CaptureFixture[str]) -> None:
    args = _parser().parse_args(["auction", "--sizes", "10,70", "--repeat", "2", "--json"])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["bidders"] for r in out["results"]] == [10, 70]
    assert out["meets_target"] is None  # 10,000 was not measured
    for row in out["results"]:
        for key in ("auction_ms", "vectorised_ms", "mutex_ms", "step_ms", "step_one_by_one_ms"):
            assert row[key] >= 0.0 and row[key.replace("_ms", "_cpu_ms")] >= 0.0
        assert row["ratio"] is None or row["ratio"] > 0


def test_bench_auction_rejects_bad_sizes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _parser().parse_args(["auction", "--sizes", "10,x"])
    assert "--sizes" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parser().parse_args(["auction", "--repeat", "0"])


def test_bench_arbiters_bid_the_same_in_columns_and_one_by_one() -> None:
    fast, slow = arbiter_speed.make_arbiter(80), arbiter_speed.make_arbiter(80, batched=False)
    a, b = fast.step((3.0, 4.0), 1.0), slow.step((3.0, 4.0), 1.0)
    assert a.holders == b.holders and a.commands == b.commands
    levels_a = [r.level for r in a.auctions["drive"].bids]
    assert levels_a == pytest.approx([r.level for r in b.auctions["drive"].bids], rel=1e-12)


def test_summary_rows_have_the_bench_all_shape() -> None:
    rows = arbiter_speed.summary(sizes=(20,), repeat=1)
    assert rows and all(set(r) == {"bench", "metric", "value", "unit", "target"} for r in rows)
