"""Numbers for ``--driver ros2`` over DDS: the command period and odom-to-command latency.

    abbra bench ros2 [--seconds 20] [--rate-hz 20] [--json]    (or python -m app.robot.ros2.bench)

Three processes on loopback, as a user runs them: the ROS-2-wire simulated base
(``python -m app.robot.ros2.sim``), the service (``abbra serve --driver ros2``) kept busy with
goto tasks, and this process, which joins the DDS domain as a silent observer of ``cmd_vel``
and ``odom``. It reports:

* the command period: differences of the ``cmd_vel`` samples' source timestamps (when the
  service published them), p50/p99/max, and the share of periods over 1.5 x nominal;
* the DDS one-way latency of ``cmd_vel`` and ``odom`` (arrival here minus source timestamp);
* the odom-to-command latency: from an odometry message's stamp (the base's publish time)
  to the command computed from it (the driver's own figures, ``GET /api/v1/robot``): DDS
  delivery plus the wait for the next control cycle plus the cycle itself.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # DDS loads on use: ``abbra bench --help`` stays quick
    from app.robot.ros2.dds import Participant


class Observer:
    """Arrival and source times of every sample on one topic, taken on its own thread."""

    def __init__(self, dds: Participant, topic: str, kind: type, qos: Any) -> None:
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        dp = dds.participant
        self.reader: DataReader[Any] = DataReader(dp, Topic(dp, topic, kind), qos=qos)
        self.samples: list[tuple[int, int]] = []
        """(source timestamp, arrival), nanoseconds of wall time."""
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name=f"observe {topic}")
        self.thread.start()

    def _run(self) -> None:
        from cyclonedds.util import duration

        while not self.stop.is_set():
            for sample in self.reader.take_iter(timeout=duration(milliseconds=200)):
                info = getattr(sample, "sample_info", None)
                if info is not None and info.valid_data:
                    self.samples.append((info.source_timestamp, time.time_ns()))
                if self.stop.is_set():
                    break

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=2.0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _end(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def run(
    seconds: float = 20.0, rate_hz: float = 20.0, domain_id: int | None = None
) -> dict[str, Any]:
    import httpx

    from app.robot.ros2 import messages as msg
    from app.robot.ros2.config import Ros2Config
    from app.robot.ros2.convert import summary_ms
    from app.robot.ros2.dds import Participant, default_qos, sensor_qos

    domain = domain_id if domain_id is not None else 180 + os.getpid() % 50
    cfg = Ros2Config(domain_id=domain)
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    py = sys.executable
    dom = ["--ros-domain-id", str(domain)]
    sim = subprocess.Popen(
        [py, "-m", "app.robot.ros2.sim", *dom, "--duration", str(seconds + 90)],
        env=env,
        stdout=subprocess.DEVNULL,
    )
    port = _free_port()
    service = subprocess.Popen(
        [py, "-m", "app.cli", "serve", "--driver", "ros2", *dom, "--port", str(port),
         "--db", ":memory:", "--rate-hz", str(rate_hz), "--log-level", "warning"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    dds = Participant(domain, cfg.dds_xml())
    cmds = Observer(dds, cfg.topic("cmd_vel"), msg.Twist, default_qos())
    odoms = Observer(dds, cfg.topic("odom"), msg.Odometry, sensor_qos())
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=5.0) as http:
            deadline = time.monotonic() + 60.0
            while True:
                try:
                    if http.get("/api/v1/robot").json()["mode"] == "running":
                        break
                except (httpx.TransportError, ValueError, KeyError):
                    pass
                if time.monotonic() > deadline:
                    raise RuntimeError("the service never saw the simulated base's odometry")
                time.sleep(0.1)
            t0 = time.time_ns()
            targets, i, task = [(6.0, 4.0), (2.5, 2.0)], 0, None
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                status = task and http.get(f"/api/v1/tasks/{task}").json()["status"]
                if task is None or status in ("completed", "missed", "failed", "cancelled"):
                    x, y = targets[i % 2]
                    i += 1
                    body = {"kind": "goto", "target": {"x": x, "y": y}}
                    task = http.post("/api/v1/tasks", json=body).json()["id"]
                time.sleep(0.2)
            t1 = time.time_ns()
            driver = http.get("/api/v1/robot").json()["driver"]
    finally:
        _end(service)
        _end(sim)
        cmds.close()
        odoms.close()
        dds.close()
    window = [(s, a) for s, a in cmds.samples if t0 <= s <= t1]
    sources = [s for s, _ in window]
    periods = [(b - a) * 1e-9 for a, b in itertools.pairwise(sources)]
    nominal = 1.0 / rate_hz
    late = sum(1 for p in periods if p > 1.5 * nominal)
    odom_window = [(s, a) for s, a in odoms.samples if t0 <= s <= t1]
    return {
        "seconds": seconds,
        "rate_hz": rate_hz,
        "gotos": i,
        "cmd_vel_messages": len(window),
        "command_period_ms": summary_ms(periods),
        "periods_over_1_5x_pct": round(100.0 * late / len(periods), 2) if periods else None,
        "cmd_vel_one_way_ms": summary_ms([(a - s) * 1e-9 for s, a in window]),
        "odom_one_way_ms": summary_ms([(a - s) * 1e-9 for s, a in odom_window]),
        "odom_to_command_ms": driver.get("odom_to_command_ms"),
        "driver_faults": driver.get("faults"),
    }


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--seconds", type=float, default=20.0, help="measured seconds (default 20)")
    ap.add_argument("--rate-hz", type=float, default=20.0, help="control rate (default 20)")
    ap.add_argument("--ros-domain-id", type=int, default=None, help="default 180 + pid %% 50")
    ap.add_argument("--json", action="store_true", help="print one JSON object")


def register(bench_subparsers: Any) -> None:
    """``abbra bench ros2``."""
    p = bench_subparsers.add_parser(
        "ros2", help="command period and odom-to-command latency of --driver ros2 over DDS"
    )
    add_arguments(p)
    p.set_defaults(func=report)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.robot.ros2.bench", description=__doc__)
    add_arguments(ap)
    return report(ap.parse_args(argv))


def report(args: argparse.Namespace) -> int:
    out = run(args.seconds, args.rate_hz, args.ros_domain_id)
    if args.json:
        print(json.dumps(out))
        return 0
    print(
        f"ros2 driver over DDS, {out['seconds']:g} s at {out['rate_hz']:g} Hz, {out['gotos']} gotos"
    )
    for key in ("command_period_ms", "cmd_vel_one_way_ms", "odom_one_way_ms", "odom_to_command_ms"):
        v = out[key] or {}
        figures = "  ".join(f"{q} {v.get(q)}" for q in ("p50", "p99", "max", "n"))
        print(f"  {key:20s} {figures}")
    print(f"  periods over 1.5x nominal: {out['periods_over_1_5x_pct']} %")
    print(f"  driver faults: {out['driver_faults']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
