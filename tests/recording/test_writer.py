"""The writer thread and rotation, on synthetic frames."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
from mcap.reader import make_reader

from app.recording import Frame, McapFile, Recorder, RotatingMcap, Scan, read_messages
from app.recording.frame import map_message
from app.recording.reader import recording_files
from app.recording.replay import replay

MAP = map_message([[0, 0, 4, 0], [4, 0, 4, 4]], [("ball", "red", (1.0, 1.0))])[1]


def _bid(behavior: str, distance: float) -> dict:
    metric = {"kind": "distance", "value": distance, "better": "lower"}
    return {"behavior": behavior, "task": behavior.upper(), "deadline": None, "time_left": None,
            "start": None, "metrics": [metric]}  # fmt: skip


def frame(cycle: int, dt: float = 0.05) -> Frame:
    t = round(cycle * dt, 6)
    inp = {"now": t, "resource": "drive", "incumbent": None, "rule": "paper", "params": {},
           "bids": [_bid("a", 2.0), _bid("b", 1.0 + cycle % 3)]}  # fmt: skip
    winner = "b" if cycle % 3 == 0 else "a"
    return Frame(t, cycle, (t, 0.0, 0.0), Scan((0.0,), (1.0,)),
                 rounds=[{"resource": "drive", "input": inp, "winner": winner}])  # fmt: skip


def test_a_full_queue_drops_and_counts_instead_of_waiting(tmp_path: Path) -> None:
    release = threading.Event()

    def slow(item: Frame) -> Frame:
        release.wait(10.0)
        return item

    rec = Recorder([McapFile(tmp_path / "a.mcap")], convert=slow, queue_size=4)
    for i in range(50):
        rec.record(frame(i))  # returns at once although the writer is stuck
    assert rec.dropped >= 50 - 4 - 1
    release.set()
    rec.close()
    assert rec.frames == 50 - rec.dropped
    assert len(list(read_messages(tmp_path / "a.mcap", ["/robot/pose"]))) == rec.frames


def test_files_rotate_by_robot_time_each_starting_with_the_map(tmp_path: Path) -> None:
    sink = RotatingMcap(tmp_path, stamp="x", max_bytes=1 << 30, max_s=5.0)
    rec = Recorder([sink], lossless=True)
    rec.set_map(MAP)
    for i in range(400):  # 20 s of robot time at 20 Hz
        rec.record(frame(i))
    rec.close()
    files = recording_files(tmp_path)
    assert [f.name for f in files] == [f"abbra-x-{i:04d}.mcap" for i in range(4)]
    for f in files:
        with open(f, "rb") as s:
            first = next(make_reader(s).iter_messages(log_time_order=True))
        assert first[1].topic == "/map"
        poses = [r.message["t"] for r in read_messages(f, ["/robot/pose"])]
        assert len(poses) == 100 and poses[-1] - poses[0] < 5.0
    report = replay(tmp_path)
    assert report.cycles == 400 and report.differences == 0


def test_files_rotate_by_size(tmp_path: Path) -> None:
    sink = RotatingMcap(tmp_path, stamp="s", max_bytes=20_000, max_s=1e9)
    rec = Recorder([sink], lossless=True)
    rec.set_map(MAP)
    for i in range(3000):
        rec.record(frame(i))
    rec.close()
    files = recording_files(tmp_path)
    assert len(files) >= 2
    total = sum(len(list(read_messages(f, ["/robot/pose"]))) for f in files)
    assert total == 3000


def test_log_times_stay_monotonic_when_robot_time_steps_back(tmp_path: Path) -> None:
    rec = Recorder([McapFile(tmp_path / "m.mcap")], lossless=True)
    for c, t in enumerate([1.0, 2.0, 1.5, 3.0]):
        rec.record(Frame(t, c, (0.0, 0.0, 0.0)))
    rec.close()
    times = [r.log_time_ns for r in read_messages(tmp_path / "m.mcap", ["/robot/pose"])]
    assert times == sorted(times) and len(times) == 4


def test_a_file_cut_short_reads_up_to_its_last_whole_chunk(tmp_path: Path) -> None:
    path = tmp_path / "whole.mcap"
    rec = Recorder([McapFile(path, chunk_size=4096)], lossless=True)
    for i in range(500):
        rec.record(frame(i))
    rec.close()
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    poses = [r.message["cycle"] for r in read_messages(cut, ["/robot/pose"])]
    assert 0 < len(poses) < 500 and poses == list(range(len(poses)))
    report = replay(cut)
    assert report.cycles > 0 and report.differences == 0


def test_bench_recording_reports_both_modes(capsys: pytest.CaptureFixture[str]) -> None:
    from app.cli import main

    args = ["bench", "recording", "--scenario", "paper-1.1", "--repeat", "1", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cycles"] == 243
    assert set(out["off"]) == {"cycle_ms_mean", "cycle_ms_median", "cycle_ms_p99"}
    assert out["on"]["bytes_per_cycle"] > 0 and out["runs"]["on"][0]["dropped"] == 0
