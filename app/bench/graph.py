"""A metric-graph world: one robot moving at speed 1 over a travel-time matrix.

The robot is always on a *segment* from node ``a`` to node ``b`` with ``remaining`` time
units still to go towards ``b`` (``remaining == 0``: it stands at ``b``). Travel time is the
matrix distance, so distance and time are the same number.

* From a node ``b`` the time to node ``k`` is ``matrix[b, k]``.
* Part-way along a segment of length ``L`` it may go on (``remaining`` to ``b``, then
  ``matrix[b, k]``) or turn around (``L - remaining`` back to ``a``, then ``matrix[a, k]``),
  whichever is shorter: :meth:`Position.times_to` gives that for every node at once.

Everything here is pure value arithmetic: :func:`step_towards` returns the new position
after moving for ``dt`` towards a waypoint; nothing reads a clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.bench.instances import FloatArray


@dataclass(frozen=True, slots=True)
class Position:
    """On the segment ``a -> b`` with ``remaining`` time units left to reach ``b``."""

    a: int
    b: int
    remaining: float = 0.0
    length: float = 0.0
    """Length of the segment (kept when the robot turns around on it)."""

    @classmethod
    def at(cls, node: int) -> Position:
        return cls(a=node, b=node, remaining=0.0, length=0.0)

    @property
    def node(self) -> int | None:
        """The node the robot stands at, or ``None`` part-way along a segment."""
        return self.b if self.remaining <= 0.0 else None

    def times_to(self, matrix: FloatArray) -> FloatArray:
        """Shortest travel time from here to every node (turning around if that is shorter)."""
        if self.remaining <= 0.0:
            return matrix[self.b]
        back = self.length - self.remaining
        ahead = self.remaining + matrix[self.b]
        behind = back + matrix[self.a]
        return np.minimum(ahead, behind)

    def waypoint(self, target: int, matrix: FloatArray) -> tuple[int, float]:
        """The segment end to head for on the way to ``target``, and the time to it."""
        if self.remaining <= 0.0:
            return target, float(matrix[self.b, target])
        back = self.length - self.remaining
        ahead = self.remaining + float(matrix[self.b, target])
        behind = back + float(matrix[self.a, target])
        if ahead <= behind:
            return self.b, self.remaining
        return self.a, back


def head_for(pos: Position, waypoint: int, matrix: FloatArray) -> Position:
    """The position heading for ``waypoint``: a new segment from a node, or the same segment
    (possibly turned around) part-way along one."""
    if pos.remaining <= 0.0:
        if waypoint == pos.b:
            return pos
        length = float(matrix[pos.b, waypoint])
        return Position(a=pos.b, b=waypoint, remaining=length, length=length)
    if waypoint == pos.b:
        return pos
    if waypoint == pos.a:  # turn around on the same segment
        return Position(a=pos.b, b=pos.a, remaining=pos.length - pos.remaining, length=pos.length)
    raise ValueError(
        f"waypoint {waypoint} is not an end of the segment {pos.a} -> {pos.b}; "
        "use Position.waypoint to choose one"
    )


def step_towards(pos: Position, dt: float) -> Position:
    """Move ``dt`` time units along the current segment (stops at its end)."""
    if dt < 0.0:
        raise ValueError(f"dt is {dt!r}; time only moves forward")
    left = pos.remaining - dt
    if left <= 1e-9:
        return Position.at(pos.b)
    return Position(a=pos.a, b=pos.b, remaining=left, length=pos.length)
