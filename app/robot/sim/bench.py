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


def measure_sweep_ms(sweeps: int = 40, goals: int = 5) -> tuple[float, float]:
    """Mean milliseconds of one distance sweep from a fresh robot cell on the default world
    (0.1 m grid), and of that sweep plus ``distance_to`` to ``goals`` goals behind walls."""
    from app.robot.map import GridMap

    grid = GridMap.from_world(default_world())
    grid.distances_from(2.0, 2.0)  # build the graph once
    targets = [(17.5, 3.0), (3.0, 12.5), (11.0, 12.0), (18.0, 13.0), (6.0, 6.0)][:goals]
    sweep_s = total_s = 0.0
    for k in range(sweeps):
        x = 1.5 + 0.1 * (k % 50)
        t0 = time.perf_counter()
        field = grid.distances_from(x, 2.0 + 0.1 * (k // 50))
        t1 = time.perf_counter()
        for gx, gy in targets:
            field.distance_to(gx, gy)
        t2 = time.perf_counter()
        sweep_s += t1 - t0
        total_s += t2 - t0
    return (1000 * sweep_s / sweeps, 1000 * total_s / sweeps)


def main() -> None:
    seconds = 60.0
    speedup = measure_speedup(seconds)
    print(f"sim: {seconds:.0f} s simulated at a 50 ms cycle, {speedup:.0f}x real time")
    sweep_ms, with_goals_ms = measure_sweep_ms()
    print(
        f"map: one sweep {sweep_ms:.1f} ms (20 x 15 m at 0.1 m, 16-connected), "
        f"with 5 string-pulled goal distances {with_goals_ms:.1f} ms"
    )
