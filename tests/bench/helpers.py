"""Tiny hand-made TSPTW instances for the benchmark tests."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from app.bench.instances import Instance, parse_instance


def instance_text(matrix: Sequence[Sequence[float]], windows: Sequence[tuple[float, float]]) -> str:
    n = len(matrix)
    lines = [str(n)]
    lines += [" ".join(f"{v:g}" for v in row) for row in matrix]
    lines += [f"{e:g} {lt:g}" for e, lt in windows]
    return "\n".join(lines) + "\n"


def make(
    matrix: Sequence[Sequence[float]], windows: Sequence[tuple[float, float]], name: str = "tiny"
) -> Instance:
    return parse_instance(instance_text(matrix, windows), Path(f"{name}.txt"))


def trap() -> Instance:
    """Nearest goes to A (1 away, due at 100) and then misses B (10 away, due at 10).

    Earliest-deadline-first serves B at 10, then A at 20. Node 1 = A, node 2 = B.
    """
    m = [[0, 1, 10], [1, 0, 10], [10, 10, 0]]
    return make(m, [(0, 1000), (0, 100), (0, 10)], "trap")


def random_instance(n_tasks: int, seed: int, width: float = 40.0) -> Instance:
    """A Dumas-like instance: windows around the arrival times of a random tour."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 50, size=(n_tasks + 1, 2))
    m = np.rint(np.linalg.norm(pts[:, None] - pts[None], axis=2))
    tour = rng.permutation(np.arange(1, n_tasks + 1))
    t = 0.0
    cur = 0
    windows = [(0.0, 0.0)] * (n_tasks + 1)
    for j in tour:
        t += m[cur, j]
        cur = int(j)
        lo = max(0.0, t - rng.uniform(0, width / 2))
        windows[int(j)] = (lo, t + rng.uniform(0, width / 2))
    windows[0] = (0.0, t + 1000.0)
    return make(m.tolist(), windows, f"rand{n_tasks}-{seed}")
