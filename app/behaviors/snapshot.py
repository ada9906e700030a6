"""The immutable picture every behavior reads in one control cycle.

:meth:`app.behaviors.Library.snapshot` builds one :class:`Snapshot` per cycle from the
driver's :class:`~app.robot.driver.Observation`: the pose, the range scan, the blobs the
camera sees, the gripper contents, plus the library's shared knowledge (distances to goals
through the :class:`~app.behaviors.navigation.DistanceOracle`, the objects whose position
the robot has learnt, how many navigation goals are waiting). Behaviors derive their metrics
from it and never write to it, so data flow is visible: driver -> snapshot -> bids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from app.behaviors.navigation import DistanceOracle
from app.robot.driver import Blob, Observation, Pose
from app.robot.world import WorldObject

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Sighting:
    """Where the robot last saw an object (world frame), and how big its blob was."""

    position: Point
    size: float
    t_s: float


@dataclass(frozen=True, slots=True)
class Snapshot:
    """One cycle's view of the robot and the world."""

    obs: Observation
    now: float
    oracle: DistanceOracle
    max_speed_mps: float
    map_known: bool
    sightings: dict[str, Sighting] = field(default_factory=dict)
    """Objects seen so far (by object name), with their estimated positions."""
    waiting_targets: int = 0
    """1 when some unfinished navigation goal has a known target (goto, known visit, ...)
    and would bid for the drive now, else 0."""
    _distances: dict[Point, float] = field(default_factory=dict, repr=False, compare=False)
    """``distance_to`` answers of this cycle: a behavior's offer and its task's estimate ask
    the same question, and the robot has not moved in between."""

    @property
    def pose(self) -> Pose:
        return self.obs.pose

    @property
    def holding(self) -> str | None:
        return self.obs.holding

    def distance_to(self, point: Point) -> float:
        """Distance the robot would drive to ``point`` (path with a map, else Euclidean)."""
        known = self._distances.get(point)
        if known is None:
            known = self._distances[point] = self.oracle.distance(self.pose, point[0], point[1])
        return known

    def straight_to(self, point: Point) -> float:
        return math.hypot(point[0] - self.pose.x_m, point[1] - self.pose.y_m)

    def blob_of(self, obj: WorldObject) -> Blob | None:
        """The biggest blob that shows ``obj`` this cycle, if the camera sees it."""
        best: Blob | None = None
        for b in self.obs.blobs:
            match = b.object == obj.name if b.object is not None else b.color == obj.color
            if match and (best is None or b.size > best.size):
                best = b
        return best


def blob_position(pose: Pose, blob: Blob) -> Point:
    """World position of a blob from its bearing and distance (estimated from size if absent)."""
    d = blob.distance_m
    if d is None or not math.isfinite(d):
        d = 0.35 / math.sqrt(max(blob.size, 1e-6))
    a = pose.heading_rad + blob.bearing_rad
    return (pose.x_m + d * math.cos(a), pose.y_m + d * math.sin(a))


def blob_distance(pose: Pose, blob: Blob) -> float:
    d = blob.distance_m
    if d is None or not math.isfinite(d):
        return 0.35 / math.sqrt(max(blob.size, 1e-6))
    return d
