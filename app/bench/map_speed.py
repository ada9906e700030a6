"""``abbra bench map``: path distances on a big ROS map (4,000 x 4,000 cells by default).

Writes a synthetic building (rooms of 10 x 10 m with 1 m doors, 0.15 m walls, a mapped area
with unknown cells around it) as a ``map_server`` YAML + PGM at 0.05 m per pixel, then times
what the service does with it: reading the file, building the planning grid (inflation at
full resolution, blocks merged to at most ``PLAN_MAX_CELLS`` cells), warming it (graph,
nearest-free index, components), and the goal-distance queries the behaviors make each
cycle (``DistanceOracle.distance``, the real code): the first one for a new goal (a bounded
sweep around the goal), the cached one (the robot moved, same goal), for a goal a room away
and one across the building, plus the planned path (``DistanceOracle.path``) to each.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOM_M = 10.0
RES_M = 0.05


def write_building(folder: Path, cells: int) -> Path:
    """A ``cells`` x ``cells`` map file of a building of rooms; returns the YAML path."""
    room = round(ROOM_M / RES_M)
    wall, door = 3, round(1.0 / RES_M)
    img = np.full((cells, cells), 205, dtype=np.uint8)
    m = 20  # unknown margin around the building
    img[m:-m, m:-m] = 254
    for k in range(m, cells - m, room):
        img[k : k + wall, m:-m] = 0
        img[m:-m, k : k + wall] = 0
    img[-m - wall : -m, m:-m] = 0
    img[m:-m, -m - wall : -m] = 0
    for k in range(m + room, cells - m - room // 2, room):
        for j in range(m, cells - m - room // 2, room):
            mid = j + room // 2 - door // 2
            img[k : k + wall, mid : mid + door] = 254
            img[mid : mid + door, k : k + wall] = 254
    (folder / "building.pgm").write_bytes(f"P5\n{cells} {cells}\n255\n".encode() + img.tobytes())
    yaml = folder / "building.yaml"
    yaml.write_text(
        "image: building.pgm\nmode: trinary\nresolution: 0.05\norigin: [-10.0, -10.0, 0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return yaml


def _ms(t0: float) -> float:
    return round(1000 * (time.perf_counter() - t0), 2)


class Ticker:
    """A thread that sleeps 1 ms at a time, like a control loop waiting for its next cycle,
    and records its longest gap: how long the work measured meanwhile kept it from running."""

    def __init__(self) -> None:
        self.longest_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stop.is_set():
            time.sleep(0.001)
            now = time.perf_counter()
            self.longest_s = max(self.longest_s, now - last)
            last = now

    def __enter__(self) -> Ticker:
        self._thread.start()
        time.sleep(0.01)
        self.longest_s = 0.0
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def measure(cells: int = 4000, in_process: bool = False) -> dict[str, Any]:
    from app.behaviors.library import PLAN_INFLATE_M
    from app.behaviors.navigation import DistanceOracle
    from app.robot.driver import Pose
    from app.robot.map import GridMap
    from app.robot.rosmap import read_map
    from app.robot.world import World

    out: dict[str, Any] = {"cells": [cells, cells], "resolution_m": RES_M}
    with tempfile.TemporaryDirectory() as tmp:
        yaml_path = write_building(Path(tmp), cells)
        t0 = time.perf_counter()
        occ = read_map(yaml_path)
        out["read_ms"] = _ms(t0)
    world = World.from_map(occ)
    t0 = time.perf_counter()
    grid = GridMap.from_world(world, inflate_m=PLAN_INFLATE_M)
    out["planning_grid_ms"] = _ms(t0)
    out["planning_cells"] = list(grid.shape)
    out["planning_resolution_m"] = grid.resolution_m
    if in_process:
        grid.worker_nodes = 2**62
    out["sweeps"] = "in-process" if in_process else "worker process"
    t0 = time.perf_counter()
    grid.warm()
    out["warm_ms"] = _ms(t0)
    oracle = DistanceOracle(grid)
    inner = occ.origin_m[0] + 20 * RES_M
    start = Pose(inner + 5.0, inner + 5.0, 0.0)  # the middle of the first room
    goals = {
        "next_room": (inner + 15.0, inner + 5.0),
        "across": (inner + (cells - 40) * RES_M - 5.0, inner + (cells - 40) * RES_M - 5.0),
    }
    for name, (gx, gy) in goals.items():
        with Ticker() as ticker:
            t0 = time.perf_counter()
            d = oracle.distance(start, gx, gy)
            first = _ms(t0)
        moved = Pose(start.x_m + 0.3, start.y_m + 0.2, 0.0)
        t0 = time.perf_counter()
        for _ in range(100):
            oracle.distance(moved, gx, gy)
        cached = round(_ms(t0) / 100, 4)
        t0 = time.perf_counter()
        path = oracle.path(moved, gx, gy)
        path_first = _ms(t0)
        t0 = time.perf_counter()
        oracle.path(moved, gx, gy)
        path_again = _ms(t0)
        out[name] = {
            "distance_m": round(d, 2),
            "straight_m": round(float(np.hypot(gx - start.x_m, gy - start.y_m)), 2),
            "first_query_ms": first,
            "other_thread_stalled_ms": round(1000 * ticker.longest_s, 1),
            "cached_query_ms": cached,
            "path_first_ms": path_first,
            "path_cached_ms": path_again,
            "waypoints": len(path),
        }
    t0 = time.perf_counter()
    full = grid.distances_from(inner + 5.0, inner + 5.0, reach_m=float("inf"))
    out["complete_sweep_ms"] = _ms(t0)
    out["complete_sweep_cells"] = int(np.isfinite(full.distances_m).sum())
    return out


def _main(args: argparse.Namespace) -> int:
    result = measure(args.cells, args.in_process)
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"map {args.cells} x {args.cells} cells at {RES_M} m: read {result['read_ms']:.0f} ms, "
        f"planning grid {result['planning_cells'][0]} x {result['planning_cells'][1]} at "
        f"{result['planning_resolution_m']:g} m in {result['planning_grid_ms']:.0f} ms, "
        f"warm {result['warm_ms']:.0f} ms; sweeps {result['sweeps']}"
    )
    for name in ("next_room", "across"):
        r = result[name]
        print(
            f"  goal {name:9s} {r['distance_m']:7.1f} m of path "
            f"({r['straight_m']:.1f} m straight): "
            f"first query {r['first_query_ms']:.1f} ms (another thread stalled "
            f"{r['other_thread_stalled_ms']:.1f} ms), cached {r['cached_query_ms']:.3f} ms; "
            f"path first {r['path_first_ms']:.1f} ms, cached {r['path_cached_ms']:.1f} ms"
        )
    print(f"  a complete sweep: {result['complete_sweep_ms']:.0f} ms")
    return 0


def register(bench_subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``abbra bench map`` to the ``bench`` sub-parsers."""
    p = bench_subparsers.add_parser(
        "map", help="path distances on a big ROS map (first and cached goal-distance queries)"
    )
    p.add_argument("--cells", type=int, default=4000, help="map side in cells (default 4000)")
    p.add_argument(
        "--in-process", action="store_true", help="sweep in this process (the small-map way)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_main)
