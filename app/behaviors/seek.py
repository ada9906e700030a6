"""Behaviors for things whose location the robot does not know: search, then centre on them.

``find`` (find-and-centre on a colour) is the paper's abstract behavior: a
:class:`~app.arbiter.ParallelBehavior` with two child goal/behavior pairs that never compete,

* :class:`CenterCamera` on the ``camera``: pan-scans while the colour is unseen, and keeps the
  camera centred on the blob once seen. It bids ``blob_size`` (higher is better).
* :class:`SeekDrive` on the ``drive``: while the colour is unseen it *wanders* (a best-guess
  exploration of the places it has not been near yet); once seen it approaches the blob and
  turns the robot to face it. It bids ``distance`` (to the sighting) and ``blob_size``.

How the unseen search bids is what makes the paper's effects emerge from the auction:

* with a deadline it bids only the deadline (no metrics), so its level is the temporal term
  alone, which grows as the deadline nears and wins the base: the robot wanders (Test 2.3);
* without one it bids (``blob_size`` 0, level 0) only when no goal with a known target waits,
  so it never displaces a known goal yet the robot searches once nothing else is left;
* once seen its position is known and it bids ``distance`` like any known target; while the
  blob is close by (tracked, within ``CLOSE_BY_M``) it adds ``blob_size``, the only bid on the
  base that carries it, so a green close by beats farther goals and wins the base
  opportunistically (Tests 1.3, 2.1), while a tight deadline still beats it (Test 2.2).

A ``visit`` of a marker of unknown location uses :class:`SeekDrive` alone, done on arrival.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from app.arbiter import Behavior, Metric, Offer
from app.behaviors.drive import Navigator, bid_time_left
from app.behaviors.navigation import bearing_to, steer
from app.behaviors.snapshot import Sighting, Snapshot, blob_distance
from app.robot.driver import CAMERA, DRIVE, Blob, CameraCommand, DriveCommand
from app.robot.world import World, WorldObject

Point = tuple[float, float]

#: ``find`` is centred when the robot faces the blob within this and is this close to it.
CENTER_BEARING_RAD = 0.18
CENTER_DISTANCE_M = 1.6
#: How close a ``find`` approaches before only turning to face the object.
APPROACH_M = 1.1
#: A blob this close is being *tracked*: its size joins the bid (opportunism close by);
#: farther away a sighting is only a location, bid like any known target.
CLOSE_BY_M = 4.0
#: Tracking survives the blob dropping out of view (noise, turning) for this long.
TRACK_LOST_S = 3.0
#: The camera is centred when the blob is this near the middle of the image (-1..1).
CENTER_IMAGE_X = 0.15
#: Exploration: metres of detour one full reversal of heading is worth.
TURN_COST_M = 2.0
#: Pan-scan amplitude and the tolerance to flip direction.
SCAN_PAN_RAD = 1.4


class Explorer:
    """Best-guess exploration: sweep coarse cells the robot has not been near yet.

    The next cell is the cheapest by distance plus a penalty for turning away from the current
    heading, so the robot sweeps rows instead of zigzagging; a cell counts as visited once the
    robot passes within ``seen_m`` of its centre.
    """

    def __init__(self, world: World, cell_m: float = 2.5, seen_m: float = 1.0) -> None:
        self.seen_m = seen_m
        w, h = world.size_m
        x0, y0 = world.origin_m
        nx, ny = max(1, round(w / cell_m)), max(1, round(h / cell_m))
        self.cells: list[Point] = []
        for j in range(ny):
            for i in range(nx):
                c = (x0 + (i + 0.5) * w / nx, y0 + (j + 0.5) * h / ny)
                if world.clearance(*c) > 0.6:
                    self.cells.append(c)
        if not self.cells:
            self.cells.append((x0 + w / 2, y0 + h / 2))
        self.visited: set[int] = set()
        self.target: int | None = None
        self._target_since = 0.0

    def observe(self, x_m: float, y_m: float) -> None:
        for i, c in enumerate(self.cells):
            if i not in self.visited and math.hypot(c[0] - x_m, c[1] - y_m) <= self.seen_m:
                self.visited.add(i)

    def skip(self) -> None:
        """Give up the current target cell (unreachable)."""
        if self.target is not None:
            self.visited.add(self.target)
            self.target = None

    def goal(
        self, x_m: float, y_m: float, heading: float, now: float, give_up_s: float = 40.0
    ) -> Point:
        if self.target is not None and now - self._target_since > give_up_s:
            self.visited.add(self.target)
            self.target = None
        if self.target is not None and self.target in self.visited:
            self.target = None
        if self.target is None:
            if len(self.visited) >= len(self.cells):
                self.visited.clear()
                self.observe(x_m, y_m)
            left = [i for i in range(len(self.cells)) if i not in self.visited]
            if not left:
                left = list(range(len(self.cells)))

            def cost(i: int) -> float:
                cx, cy = self.cells[i]
                d = math.hypot(cx - x_m, cy - y_m)
                turn = 0.0 if d < 1e-9 else 1.0 - math.cos(math.atan2(cy - y_m, cx - x_m) - heading)
                return d + TURN_COST_M * turn

            self.target = min(left, key=cost)
            self._target_since = now
        return self.cells[self.target]


class SeekDrive(Behavior):
    """Search for ``obj`` and, once seen, approach it (``find`` drive child, unknown ``visit``)."""

    def __init__(
        self,
        id: str,
        obj: WorldObject,
        world: World,
        *,
        has_deadline: bool,
        arrive_m: float | None = None,
        kind: str = "find",
        when: Callable[[Snapshot], bool] | None = None,
    ) -> None:
        super().__init__(id, DRIVE, kind=kind)
        self.obj = obj
        self.when = when
        self.has_deadline = has_deadline
        self.arrive_m = arrive_m
        """``None``: centre on it (find); a number: done within that distance (visit)."""
        self.explorer = Explorer(world)
        self.nav = Navigator()
        self.tracking = False

    def _sighting(self, snapshot: Snapshot) -> Sighting | None:
        return snapshot.sightings.get(self.obj.name)

    def searching(self, snapshot: Snapshot) -> bool:
        return self._sighting(snapshot) is None

    def offer(self, snapshot: Snapshot, now: float) -> Offer | None:
        pose = snapshot.pose
        self.explorer.observe(pose.x_m, pose.y_m)
        if self.when is not None and not self.when(snapshot):
            return None
        seen = self._sighting(snapshot)
        if seen is not None:
            d = snapshot.straight_to(seen.position)
            metrics = [Metric("distance", d, "lower")]
            blob = snapshot.blob_of(self.obj)
            close = blob is not None and blob_distance(pose, blob) <= CLOSE_BY_M
            recent = now - seen.t_s <= TRACK_LOST_S
            self.tracking = close or (self.tracking and recent)
            if self.tracking:
                size = blob.size if blob is not None else seen.size
                metrics.append(Metric("blob_size", size, "higher"))
            return Offer(
                metrics, time_left=bid_time_left(max(0.0, d - self._stand_off()), snapshot)
            )
        if self.has_deadline:
            return Offer([], time_left=0.0)
        if snapshot.waiting_targets > 0:
            return None
        return Offer([Metric("blob_size", 0.0, "higher")], time_left=0.0)

    def estimate_s(self, snapshot: Snapshot) -> float:
        """Plain seconds to finish once seen (0.0 while unseen: a search cannot be timed)."""
        seen = self._sighting(snapshot)
        if seen is None:
            return 0.0
        d = max(0.0, snapshot.straight_to(seen.position) - self._stand_off())
        return d / snapshot.max_speed_mps

    def _stand_off(self) -> float:
        return APPROACH_M if self.arrive_m is None else 0.0

    def command(self, snapshot: Snapshot, now: float) -> DriveCommand:
        pose = snapshot.pose
        seen = self._sighting(snapshot)
        if seen is None:
            goal = self.explorer.goal(pose.x_m, pose.y_m, pose.heading_rad, now)
            if snapshot.map_known and not self.nav.planned_path(snapshot, goal):
                self.explorer.skip()  # no way there on the map: try the next place
                goal = self.explorer.goal(pose.x_m, pose.y_m, pose.heading_rad, now)
            return self.nav.command(snapshot, goal, now)
        d = snapshot.straight_to(seen.position)
        blob = snapshot.blob_of(self.obj)
        bearing = blob.bearing_rad if blob is not None else bearing_to(pose, *seen.position)
        if self.arrive_m is None and d <= APPROACH_M:
            return DriveCommand(0.0, max(-1.0, min(1.0, 2.0 * bearing)))
        if d < 2.0:
            return steer(bearing, snapshot.max_speed_mps, distance_m=d)
        return self.nav.command(snapshot, seen.position, now)

    def done(self, snapshot: Snapshot, now: float) -> bool:
        seen = self._sighting(snapshot)
        if seen is None:
            return False
        if self.arrive_m is not None:
            return snapshot.straight_to(seen.position) <= self.arrive_m
        blob = snapshot.blob_of(self.obj)
        if blob is None:
            return False
        return (
            abs(blob.bearing_rad) <= CENTER_BEARING_RAD
            and snapshot.straight_to(seen.position) <= CENTER_DISTANCE_M
        )

    def planned_path(self, snapshot: Snapshot) -> list[Point] | None:
        seen = self._sighting(snapshot)
        if seen is not None:
            return self.nav.planned_path(snapshot, seen.position)
        if self.explorer.target is not None:
            return self.nav.planned_path(snapshot, self.explorer.cells[self.explorer.target])
        return None


class CenterCamera(Behavior):
    """Pan-scan for ``obj`` while unseen; keep the camera centred on its blob once seen."""

    def __init__(self, id: str, obj: WorldObject, *, scan_pan_rad: float = SCAN_PAN_RAD) -> None:
        super().__init__(id, CAMERA, kind="center-camera")
        self.obj = obj
        self.scan_pan_rad = scan_pan_rad
        self._scan_dir = 1.0

    def offer(self, snapshot: Snapshot, now: float) -> Offer | None:
        blob = snapshot.blob_of(self.obj)
        size = blob.size if blob is not None else 0.0
        return Offer([Metric("blob_size", size, "higher")], time_left=0.0)

    def command(self, snapshot: Snapshot, now: float) -> CameraCommand:
        pan = snapshot.obs.camera_pan_rad or 0.0
        blob = snapshot.blob_of(self.obj)
        if blob is not None:
            return CameraCommand(pan_rad=_clamp(blob.bearing_rad, self.scan_pan_rad + 0.3))
        seen = snapshot.sightings.get(self.obj.name)
        if seen is not None:
            b = bearing_to(snapshot.pose, *seen.position)
            return CameraCommand(pan_rad=_clamp(b, self.scan_pan_rad + 0.3))
        target = self._scan_dir * self.scan_pan_rad
        if abs(pan - target) < 0.08:
            self._scan_dir = -self._scan_dir
            target = self._scan_dir * self.scan_pan_rad
        return CameraCommand(pan_rad=target)

    def done(self, snapshot: Snapshot, now: float) -> bool:
        blob: Blob | None = snapshot.blob_of(self.obj)
        return blob is not None and abs(blob.image_x) <= CENTER_IMAGE_X


def _clamp(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))
