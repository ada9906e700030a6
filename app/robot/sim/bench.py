"""How much faster than real time the simulation runs (``python -m app.robot.sim``).

Drives the robot around the default world for ``seconds_sim`` simulated seconds with the
runtime's 50 ms cycle (one ``advance`` and one ``apply`` per cycle: physics, camera, range fan
and blob detection all included) and divides simulated by wall-clock time.
"""

from __future__ import annotations

import math
import time

from app.robot.driver import CAMERA, DRIVE, CameraCommand, DriveCommand, Pose
from app.robot.sim.config import SimConfig
from app.robot.sim.driver import SimDriver
from app.robot.world import default_world


def measure_speedup(seconds_sim: float = 60.0, cycle_s: float = 0.05) -> float:
    """Simulated seconds per wall-clock second for a typical headless run."""
    if not (math.isfinite(seconds_sim) and seconds_sim > 0):
        raise ValueError(f"seconds_sim must be a positive number, got {seconds_sim!r}")
    sim = SimDriver(default_world(), Pose(2.0, 2.0, 0.0), SimConfig(seed=1))
    cycles = max(1, round(seconds_sim / cycle_s))
    t0 = time.perf_counter()
    for k in range(cycles + 1):
        now = k * cycle_s
        obs = sim.advance(now)
        near = obs.ranges.min_range(math.radians(40.0))
        turn = 1.0 if near < 1.0 else 0.3 * math.sin(0.2 * now)
        sim.apply(
            {
                DRIVE: DriveCommand(0.2 if near < 1.0 else 1.0, turn),
                CAMERA: CameraCommand(math.sin(0.5 * now)),
            }
        )
    wall = time.perf_counter() - t0
    return (cycles * cycle_s) / wall if wall > 0 else math.inf


def main() -> None:
    seconds = 60.0
    speedup = measure_speedup(seconds)
    print(f"sim: {seconds:.0f} s simulated at a 50 ms cycle, {speedup:.0f}x real time")
