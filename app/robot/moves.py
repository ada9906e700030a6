"""The moves of a grid planner: 8, 16 or 32 neighbours, none cutting a corner.

Each move goes from a cell centre to another; :func:`moves` lists, with each, the cells its
straight segment touches besides its ends, which must all be free, so no move cuts the
corner of an obstacle (a diagonal needs both cells beside the corner it passes).
"""

from __future__ import annotations

import math

Cell = tuple[int, int]

_PRIMITIVES = {
    8: ((0, 1), (1, 1)),
    16: ((0, 1), (1, 1), (1, 2)),
    32: ((0, 1), (1, 1), (1, 2), (1, 3), (2, 3)),
}
"""First-octant moves of each neighbourhood; the rest follow by symmetry. The grid metric's
worst error against Euclidean: 8.2 % (8), 2.7 % (16), 1.3 % (32)."""


def _cells_crossed(dr: int, dc: int) -> list[Cell]:
    """The cells (besides its ends) that the straight move between two cell centres touches.

    All must be free, so no move cuts a corner. Sampled just either side of the line, so a
    move through a cell corner (a diagonal) needs both cells beside that corner.
    """
    crossed: set[Cell] = set()
    length = math.hypot(dr, dc)
    nr, nc = -dc / length * 1e-6, dr / length * 1e-6
    for k in range(1, 256):
        t = k / 256
        for side in (-1.0, 1.0):
            cell = (
                math.floor(t * dr + side * nr + 0.5),
                math.floor(t * dc + side * nc + 0.5),
            )
            if cell not in ((0, 0), (dr, dc)):
                crossed.add(cell)
    return sorted(crossed)


def moves(neighbourhood: int) -> tuple[tuple[int, int, tuple[Cell, ...]], ...]:
    """(d_row, d_col, cells crossed) of every move of an 8-, 16- or 32-neighbourhood."""
    if neighbourhood not in _PRIMITIVES:
        raise ValueError(f"neighbourhood must be 8, 16 or 32, got {neighbourhood!r}")
    moves: set[Cell] = set()
    for a, b in _PRIMITIVES[neighbourhood]:
        for sa in (-1, 1):
            for sb in (-1, 1):
                moves.add((a * sa, b * sb))
                moves.add((b * sa, a * sb))
    return tuple((dr, dc, tuple(_cells_crossed(dr, dc))) for dr, dc in sorted(moves))
