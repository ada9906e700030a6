"""Getting the base somewhere: distances to goals and the drive commands that get there.

Two ways of knowing the world, as in the paper's phases:

* **map known** (phase 3): a distance field rooted at each goal is computed once on the
  occupancy grid and cached (keyed by the goal's cell); the robot's true path distance is an
  O(1) lookup of its cell each cycle, and the planned path is a descent of that field from
  the robot. :class:`PathFollower` pursues a look-ahead point on that path.
* **map unknown** (phases 1-2): the distance is Euclidean and the robot heads straight at the
  goal, getting around walls by *reacting* to its range scan (:func:`reactive_command`, a
  Bug2 variant): blocked, it follows the obstacle's boundary on the side where it ends first
  (:func:`follow_wall` steers on the nearest obstacle point, so it rounds wall ends), and
  leaves it once the way is clear and it is closer to the goal than where it met the obstacle,
  so it slides along walls and out of pockets instead of dithering in front of them. Blocked
  again where it met an obstacle before, it has gone round a loop, and takes the other side.

Everything here is pure geometry over plain values: no clock, no I/O.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from app.robot.driver import DriveCommand, Pose, RangeScan

if TYPE_CHECKING:
    from app.robot.map import DistanceField, GridMap

Point = tuple[float, float]

#: Robot body radius used for clearance checks (the RMP is about 0.6 m wide).
ROBOT_RADIUS_M = 0.32
#: How far ahead a direction must be clear to count as free.
LOOKAHEAD_M = 1.3
#: Look-ahead used to decide which way round an obstacle to go.
SIDE_LOOKAHEAD_M = 3.5
#: Cells of distance fields an oracle keeps (~12 bytes each: ~400 MB), so that a long search on
#: a big map (a field per exploration goal) does not grow without bound.
FIELD_CELLS_KEPT = 32_000_000
#: Extra side margin around the body when checking a corridor.
SIDE_MARGIN_M = 0.12


def wrap(angle_rad: float) -> float:
    """An angle folded into (-pi, pi]."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def bearing_to(pose: Pose, x_m: float, y_m: float) -> float:
    """Direction of a point relative to the robot's heading, positive to the left."""
    return wrap(math.atan2(y_m - pose.y_m, x_m - pose.x_m) - pose.heading_rad)


def steer(
    heading_error_rad: float,
    max_speed_mps: float,
    *,
    distance_m: float = math.inf,
    gain: float = 2.2,
    max_turn_radps: float = 1.6,
) -> DriveCommand:
    """A unicycle command that turns toward ``heading_error_rad`` and slows when misaligned."""
    angular = max(-max_turn_radps, min(max_turn_radps, gain * heading_error_rad))
    align = math.cos(heading_error_rad)
    if abs(heading_error_rad) > 1.2:
        align = 0.0
    speed = max_speed_mps * max(0.0, align) ** 2
    speed = min(speed, max(0.15, 0.9 * distance_m))
    return DriveCommand(linear_mps=speed, angular_radps=angular)


# -- distances ------------------------------------------------------------------------------


class DistanceOracle:
    """Distances and paths to goals: true path length on a grid, or Euclidean without one.

    With a grid, one field per goal cell is computed on first use and kept: the map is
    static, so every later query is a lookup of the robot's cell. At most
    ``FIELD_CELLS_KEPT`` cells' worth of fields are kept (12 bytes a cell; the oldest goes).
    """

    def __init__(self, grid: GridMap | None) -> None:
        self.grid = grid
        self._fields: dict[tuple[int, int], DistanceField] = {}

    @property
    def planning(self) -> bool:
        return self.grid is not None

    def use_grid(self, grid: GridMap | None) -> None:
        """Plan on ``grid`` from now on (a new map); the fields of the old one are dropped."""
        self.grid = grid
        self._fields.clear()

    def has_field(self, x_m: float, y_m: float) -> bool:
        """Whether the field to (x, y) is computed already (always true without a grid)."""
        return self.grid is None or self.grid.cell_of(x_m, y_m) in self._fields

    def field_to(self, x_m: float, y_m: float) -> DistanceField | None:
        """The (cached) distance field rooted at the goal's cell."""
        if self.grid is None:
            return None
        key = self.grid.cell_of(x_m, y_m)
        found = self._fields.get(key)
        if found is None:
            found = self.grid.distances_from(x_m, y_m)
            self._fields[key] = found
            rows, cols = self.grid.shape
            if len(self._fields) > max(16, FIELD_CELLS_KEPT // (rows * cols)):
                del self._fields[next(iter(self._fields))]  # the oldest goal's field
        return found

    def distance(self, pose: Pose, x_m: float, y_m: float) -> float:
        """Path length from the robot to (x, y): grid path when planning, else Euclidean."""
        straight = math.hypot(x_m - pose.x_m, y_m - pose.y_m)
        field = self.field_to(x_m, y_m)
        if field is None:
            return straight
        d = field.grid_distance_to(pose.x_m, pose.y_m)
        if not math.isfinite(d):
            return math.inf
        # In plain sight the path is the straight line (exact); otherwise the 16-connected
        # grid metric, within ~3 % of the true length, never less than the line.
        if self.grid is not None and self.grid.segment_free(pose.x_m, pose.y_m, x_m, y_m):
            return straight
        return max(straight, d)

    def travel_m(self, a: Point, b: Point) -> float:
        """Path length from ``a`` to ``b`` (same rules as :meth:`distance`, from a point)."""
        straight = math.hypot(b[0] - a[0], b[1] - a[1])
        field = self.field_to(b[0], b[1])
        if field is None:
            return straight
        d = field.grid_distance_to(a[0], a[1])
        if not math.isfinite(d):
            return math.inf
        if self.grid is not None and self.grid.segment_free(a[0], a[1], b[0], b[1]):
            return straight
        return max(straight, d)

    def path(self, pose: Pose, x_m: float, y_m: float) -> list[Point]:
        """Waypoints robot -> goal (straight line without a grid; ``[]`` if unreachable)."""
        field = self.field_to(x_m, y_m)
        if field is None:
            return [(pose.x_m, pose.y_m), (x_m, y_m)]
        back = field.path_to(pose.x_m, pose.y_m)
        if not back:
            return []
        path = list(reversed(back))
        path[0] = (pose.x_m, pose.y_m)
        path[-1] = (x_m, y_m)
        return path


# -- following a planned path ----------------------------------------------------------------


def lookahead_point(path: list[Point], x_m: float, y_m: float, ahead_m: float) -> Point:
    """The point ``ahead_m`` along ``path`` beyond its point closest to (x, y)."""
    if len(path) == 1:
        return path[0]
    best_i, best_u, best_d = 0, 0.0, math.inf
    for i in range(len(path) - 1):
        (ax, ay), (bx, by) = path[i], path[i + 1]
        dx, dy = bx - ax, by - ay
        seg2 = dx * dx + dy * dy
        u = 0.0 if seg2 == 0.0 else max(0.0, min(1.0, ((x_m - ax) * dx + (y_m - ay) * dy) / seg2))
        d = math.hypot(ax + u * dx - x_m, ay + u * dy - y_m)
        if d < best_d:
            best_i, best_u, best_d = i, u, d
    left = ahead_m
    i, u = best_i, best_u
    while i < len(path) - 1:
        (ax, ay), (bx, by) = path[i], path[i + 1]
        seg = math.hypot(bx - ax, by - ay)
        rest = seg * (1.0 - u)
        if rest >= left and seg > 0.0:
            f = u + left / seg
            return (ax + f * (bx - ax), ay + f * (by - ay))
        left -= rest
        i, u = i + 1, 0.0
    return path[-1]


class PathFollower:
    """Pure pursuit along a planned path, re-planned when the robot strays or every few s."""

    def __init__(self, replan_s: float = 15.0, stray_m: float = 0.6) -> None:
        self.replan_s = replan_s
        self.stray_m = stray_m
        self.path: list[Point] = []
        self._goal: Point | None = None
        self._planned_t: float = -math.inf

    def current(self, oracle: DistanceOracle, pose: Pose, goal: Point, now: float) -> list[Point]:
        stale = (
            not self.path
            or self._goal != goal
            or now - self._planned_t >= self.replan_s
            or math.dist(self.path[0], (pose.x_m, pose.y_m)) > 4.0
            or _distance_to_path(self.path, pose.x_m, pose.y_m) > self.stray_m
        )
        if stale:
            self.path = oracle.path(pose, *goal)
            self._goal = goal
            self._planned_t = now
        return self.path

    def command(
        self, oracle: DistanceOracle, pose: Pose, goal: Point, now: float, max_speed_mps: float
    ) -> DriveCommand:
        path = self.current(oracle, pose, goal, now)
        remaining = math.hypot(goal[0] - pose.x_m, goal[1] - pose.y_m)
        if not path:
            return steer(bearing_to(pose, *goal), max_speed_mps, distance_m=remaining)
        tx, ty = lookahead_point(path, pose.x_m, pose.y_m, 0.9)
        return steer(bearing_to(pose, tx, ty), max_speed_mps, distance_m=remaining)


def _distance_to_path(path: list[Point], x_m: float, y_m: float) -> float:
    if len(path) < 2:
        return math.inf if not path else math.dist(path[0], (x_m, y_m))
    best = math.inf
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        dx, dy = bx - ax, by - ay
        seg2 = dx * dx + dy * dy
        u = 0.0 if seg2 == 0.0 else max(0.0, min(1.0, ((x_m - ax) * dx + (y_m - ay) * dy) / seg2))
        best = min(best, math.hypot(ax + u * dx - x_m, ay + u * dy - y_m))
    return best


# -- reacting to obstacles (no map) -----------------------------------------------------------


@dataclass(slots=True)
class ReactiveState:
    """Memory of the bug-like avoider (a Bug2 variant on the range scan)."""

    side: int = 0
    """0: heading for the goal; +1: following an obstacle kept on the right (turning left
    round it); -1: kept on the left."""
    hit_m: float = math.inf
    """Distance to the goal where the current obstacle was met."""
    follow_cycles: int = 0
    """Cycles spent following the current obstacle."""
    last_side: int = 0
    """The side of the last obstacle, reused when blocked again close to where it was left."""
    left_at: Point | None = None
    """Where the robot left the last obstacle."""
    hits: list[tuple[Point, int]] = field(default_factory=list)
    """Where obstacles were met on the way to this goal, and the side taken there (the most
    recent :data:`HITS_KEPT`): met again at one of them, the robot has gone round a loop, and
    takes the other side (Sankaranarayanan and Vidyasagar's Alg1 rule)."""


#: Blocked again within this distance of where it left an obstacle: same obstacle, same side.
REUSE_SIDE_M = 1.0
#: Distance kept from a followed wall (robot centre to wall).
WALL_M = 0.8
#: Nothing this close on the followed side: the obstacle is behind us, head for the goal.
LOST_WALL_M = 2.2
#: Leave the wall only this much closer to the goal than where it was met (Bug2's rule).
LEAVE_GAIN_M = 0.25
#: Following one obstacle this long without leaving it: try the other way round.
FOLLOW_LIMIT_CYCLES = 900
#: Blocked within this distance of an earlier hit point: the same place again.
HIT_AGAIN_M = 1.0
#: Hit points a goal remembers.
HITS_KEPT = 32

_CANDIDATES = np.linspace(-math.pi, math.pi, 72, endpoint=False)


def free_directions(
    scan: RangeScan, ahead_m: float, radius_m: float = ROBOT_RADIUS_M + SIDE_MARGIN_M
) -> np.ndarray:
    """For each of 72 candidate headings (relative), whether the corridor ahead is clear."""
    if not scan.ranges_m:
        return np.ones(len(_CANDIDATES), dtype=bool)
    beams = np.asarray(scan.angles_rad, dtype=float)
    ranges = np.asarray(scan.ranges_m, dtype=float)
    near = ranges < ahead_m + radius_m
    if not near.any():
        return np.ones(len(_CANDIDATES), dtype=bool)
    b, r = beams[near], ranges[near]
    diff = b[None, :] - _CANDIDATES[:, None]
    forward = r[None, :] * np.cos(diff)
    lateral = np.abs(r[None, :] * np.sin(diff))
    blocked = (forward > -0.05) & (forward < ahead_m) & (lateral < radius_m)
    return np.asarray(~blocked.any(axis=1))


def choose_side(scan: RangeScan, goal_bearing_rad: float, distance_m: float) -> int:
    """+1 (round the obstacle to the left) or -1: where it ends first, over a long look-ahead."""
    ahead = max(0.5, min(LOOKAHEAD_M, distance_m))
    free = free_directions(scan, ahead)
    if not free.any():
        return 1
    offsets = np.asarray([wrap(a - goal_bearing_rad) for a in _CANDIDATES])
    wide = free_directions(scan, SIDE_LOOKAHEAD_M) & free
    pool = wide if wide.any() else free
    cands = np.flatnonzero(pool)
    best = cands[int(np.argmin(np.abs(offsets[cands])))]
    return 1 if offsets[best] >= 0 else -1


def follow_wall(scan: RangeScan, side: int, max_speed_mps: float) -> DriveCommand | None:
    """Keep the nearest obstacle point at :data:`WALL_M`, square to the robot's right
    (``side`` +1) or left (-1), and drive along it; ``None`` when nothing is near to follow.

    Steering on the nearest point (not on a fixed beam) makes the robot swing round a wall's
    end at the same distance instead of losing it.
    """
    if not scan.ranges_m:
        return None
    beams = np.asarray(scan.angles_rad, dtype=float)
    ranges = np.asarray(scan.ranges_m, dtype=float)
    on_side = (beams * side) <= 0.35
    if not on_side.any():
        return None
    idx = np.flatnonzero(on_side)
    i = int(idx[np.argmin(ranges[idx])])
    r_min, a_min = float(ranges[i]), float(beams[i])
    if r_min > LOST_WALL_M:
        return None
    front = scan.min_range(0.45)
    if front < WALL_M:
        return DriveCommand(0.05 * max_speed_mps, side * 1.0)  # wall ahead: turn away
    square = wrap(a_min + side * math.pi / 2)  # 0 when the nearest point is abeam
    angular = 1.3 * square + side * 1.6 * (WALL_M - r_min)
    angular = max(-1.0, min(1.0, angular))
    speed = max_speed_mps * (0.15 + 0.5 * max(0.0, 1.0 - abs(angular) / 1.2))
    return DriveCommand(speed, angular)


def _clear_to_goal(
    scan: RangeScan, goal_bearing_rad: float, distance_m: float, *, whole: bool = False
) -> bool:
    """Whether the corridor straight to the goal is clear up to the look-ahead (``whole``:
    all the way to the goal, as far as the sensor reaches)."""
    if not scan.ranges_m:
        return True
    if whole and distance_m > scan.max_range_m - 0.2:
        return False
    ahead = distance_m if whole else max(0.5, min(LOOKAHEAD_M, distance_m))
    beams = np.asarray(scan.angles_rad, dtype=float)
    ranges = np.asarray(scan.ranges_m, dtype=float)
    diff = beams - goal_bearing_rad
    forward = ranges * np.cos(diff)
    lateral = np.abs(ranges * np.sin(diff))
    radius = ROBOT_RADIUS_M + SIDE_MARGIN_M
    return not bool(((forward > -0.05) & (forward < ahead) & (lateral < radius)).any())


def _hit_side(
    state: ReactiveState, pose: Pose, scan: RangeScan, bearing: float, distance: float
) -> int:
    """The side to follow a newly met obstacle on: the other one than last time when the
    robot is back at an earlier hit point (that way led round a loop), else
    :func:`choose_side`."""
    here = (pose.x_m, pose.y_m)
    for i, (point, side) in enumerate(state.hits):
        if math.dist(point, here) < HIT_AGAIN_M:
            del state.hits[i]
            state.hits.append((here, -side))
            return -side
    side = choose_side(scan, bearing, distance)
    state.hits.append((here, side))
    del state.hits[:-HITS_KEPT]
    return side


def reactive_command(
    pose: Pose,
    scan: RangeScan,
    goal: Point,
    state: ReactiveState,
    max_speed_mps: float,
) -> DriveCommand:
    """Head for ``goal`` by Euclidean bearing, getting around walls by reacting.

    Straight at the goal while the corridor to it is clear; blocked, the robot follows the
    obstacle's boundary on one side (the side where it ends first) and leaves it once the way
    to the goal is clear *and* it is closer to the goal than where it met the obstacle
    (Bug2's rule: it cannot be lured back into a pocket). A wall lost from the scan ends the
    following too, so a side can lead round a loop to the same hit point: there the robot
    takes the other side (:func:`_hit_side`).
    """
    distance = math.hypot(goal[0] - pose.x_m, goal[1] - pose.y_m)
    bearing = bearing_to(pose, *goal)
    clear = _clear_to_goal(scan, bearing, distance)
    if state.side != 0:
        state.follow_cycles += 1
        seen_through = clear and _clear_to_goal(scan, bearing, distance, whole=True)
        if clear and (distance < state.hit_m - LEAVE_GAIN_M or seen_through):
            state.last_side, state.side, state.left_at = state.side, 0, (pose.x_m, pose.y_m)
        elif state.follow_cycles > FOLLOW_LIMIT_CYCLES:
            state.side, state.follow_cycles, state.hit_m = -state.side, 0, distance
    if state.side == 0:
        if clear:
            cmd = steer(bearing, max_speed_mps, distance_m=distance)
            front = scan.min_range(0.5) if scan.ranges_m else math.inf
            if front < ROBOT_RADIUS_M + 0.25:
                cmd = DriveCommand(min(cmd.linear_mps, 0.2), cmd.angular_radps)
            return cmd
        reuse = (
            state.last_side != 0
            and state.left_at is not None
            and math.dist(state.left_at, (pose.x_m, pose.y_m)) < REUSE_SIDE_M
        )
        state.side = state.last_side if reuse else _hit_side(state, pose, scan, bearing, distance)
        state.hit_m = distance
        state.follow_cycles = 0
    along = follow_wall(scan, state.side, max_speed_mps)
    if along is None:  # nothing left to follow: go for the goal again
        state.last_side, state.side, state.left_at = state.side, 0, (pose.x_m, pose.y_m)
        return steer(bearing, max_speed_mps, distance_m=distance)
    return along
