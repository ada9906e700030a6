"""The behavior library: turns task requests into goals with behaviors (paper section 4.1).

One :class:`Library` per robot and world. The runtime and the scenario runner use it the
same way each control cycle::

    obs = await driver.read(now)
    snap = lib.snapshot(obs, now)          # distances, sightings: shared knowledge
    res = arbiter.step(snap, now)
    await driver.write(res.commands, now)

and, for each request, ``lib.validate(spec)`` (``ValueError`` naming the field) then
``arbiter.add(lib.build_goal(spec))``; ``lib.standing_goals()`` are added once at start.
Given a ``map_source`` (a driver that learns the map from the robot, ROS 2), each snapshot
first swaps in a newer map when there is one (:meth:`Library.use_map`).

What each task kind spawns is in :mod:`app.behaviors.task_goals`; each request's own late
policy is honoured (``late_policy`` here only records the server's default). For ABBRA-plus
(:mod:`app.behaviors.plus_lookahead`) the library tells where each drive bidder is going
(:meth:`Library.drive_goal`) and the travel between places (:meth:`Library.travel_matrix`);
``lib.install_plus(arbiter)`` puts the rule on the drive mutex.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from app.arbiter import Goal, LatePolicy
from app.behaviors.drive import ARRIVE_M, GotoBehavior, SafeAvoid
from app.behaviors.navigation import DistanceOracle
from app.behaviors.plus_lookahead import TravelTimes, install_plus
from app.behaviors.seek import SeekDrive
from app.behaviors.snapshot import Sighting, Snapshot, blob_position
from app.behaviors.task_goals import task_goal
from app.robot.driver import CAMERA, DRIVE, GRIPPER, MapSource, Observation
from app.robot.world import ON_WALL_M, World
from app.tasks import TaskKind, TaskSpec

if TYPE_CHECKING:
    from app.arbiter import Arbiter
    from app.arbiter.column_auction import FloatArray
    from app.plus import PlusRule
    from app.robot.map import GridMap

Point = tuple[float, float]

RESOURCES: dict[TaskKind, frozenset[str]] = {
    TaskKind.GOTO: frozenset({DRIVE}),
    TaskKind.VISIT: frozenset({DRIVE}),
    TaskKind.FIND: frozenset({DRIVE, CAMERA}),
    TaskKind.PICK: frozenset({DRIVE, GRIPPER}),
    TaskKind.DROP: frozenset({DRIVE, GRIPPER}),
}

#: Planning keeps the robot's centre this far from walls (body radius ~0.3 m plus a margin).
PLAN_INFLATE_M = 0.4
#: Target points whose verdict :meth:`Library._check_target` keeps.
_TARGET_CACHE = 4096
#: Snapshots between two sweeps that forget the entries of finished goals.
_FORGET_EVERY = 20
#: Weight of a new sighting in the running estimate of an object's position.
SIGHTING_GAIN = 0.35


@dataclass(slots=True)
class _Entry:
    """What the library remembers of a goal it built. The goal is held weakly: once the
    caller (the arbiter) lets go of it, the library forgets it too."""

    spec: TaskSpec
    goal_ref: weakref.ref[Goal]
    drive: GotoBehavior | SeekDrive | None

    @property
    def live(self) -> bool:
        goal = self.goal_ref()
        return goal is not None and not goal.status.finished


class Library:
    """Builds goals for task requests and the per-cycle snapshot they bid from."""

    def __init__(
        self,
        world: World,
        map_known: bool = True,
        max_speed_mps: float = 1.0,
        grid: GridMap | None = None,
        late_policy: str | LatePolicy = "drop",
        resources: Iterable[str] = (DRIVE, CAMERA, GRIPPER),
        map_source: MapSource | None = None,
    ) -> None:
        if not (math.isfinite(max_speed_mps) and max_speed_mps > 0):
            raise ValueError(f"max_speed_mps: must be a positive number, got {max_speed_mps!r}")
        self.world = world
        self.map_known = map_known
        self.max_speed_mps = float(max_speed_mps)
        self.late_policy = LatePolicy(late_policy)
        self.resources = frozenset(resources)
        if grid is None and map_known:
            from app.robot.map import GridMap

            grid = GridMap.from_world(world, inflate_m=PLAN_INFLATE_M)
        self.grid = grid
        self.oracle = DistanceOracle(grid if map_known else None)
        if grid is not None and map_known:
            grid.warm()
        self._entries: dict[str, _Entry] = {}
        self._seeking: dict[str, _Entry] = {}  # entries whose drive is a search
        self._sightings: dict[str, Sighting] = {}
        self._drive_task: dict[str, str] = {}  # drive behavior id -> task id (plus bidding)
        self.travel = TravelTimes(self.oracle, self.max_speed_mps)
        self._snap: Snapshot | None = None
        self._cycles = 0
        self._target_verdicts: dict[Point, str | None] = {}  # None: fine, else why refused
        self.map_source = map_source  # a driver that publishes the map (ROS 2)
        self.map_version: int | None = None

    def use_map(self, world: World, grid: GridMap) -> None:
        """Plan on a new world and grid (a map the robot published); built goals keep going
        (the same oracle answers on the new grid); kept target verdicts are forgotten."""
        grid.warm()
        self.world = world
        self.grid = grid
        self.map_known = True
        self.oracle.use_grid(grid)
        self._target_verdicts.clear()

    # -- requests -------------------------------------------------------------------------
    def resources_for(self, kind: TaskKind | str) -> frozenset[str]:
        return RESOURCES[TaskKind(kind)]

    def validate(self, spec: TaskSpec) -> None:
        """Raise ``ValueError`` whose message starts with the offending field."""
        need = self.resources_for(spec.kind)
        missing = sorted(need - self.resources)
        if missing:
            raise ValueError(
                f"kind: {spec.kind.value!r} needs {', '.join(missing)}, which this robot lacks "
                f"(it has {', '.join(sorted(self.resources))})"
            )
        if spec.kind in (TaskKind.GOTO, TaskKind.DROP):
            if spec.target is None:
                raise ValueError(f"target: kind {spec.kind.value!r} needs a target")
            self._check_target(spec.target)
        if spec.kind in (TaskKind.VISIT, TaskKind.FIND, TaskKind.PICK):
            obj = self.world.object(spec.object or "")
            if obj is None:
                names = ", ".join(o.name for o in self.world.objects) or "none"
                raise ValueError(
                    f"object: no object named {spec.object!r} in the world (known: {names})"
                )
            if spec.kind is TaskKind.PICK and not obj.portable:
                raise ValueError(f"object: {obj.name!r} cannot be picked up")
        if spec.deadline_t is not None and not math.isfinite(spec.deadline_t):
            raise ValueError(f"deadline: {spec.deadline_t!r} is not a finite time")

    def unplanned(self, kind: TaskKind, target: Point | None, name: str | None) -> Point | None:
        """The goal point a request will drive to, when the map has no path field for it yet
        (computing one is a shortest-path sweep of the whole grid: milliseconds of CPU).
        ``None`` when nothing needs computing, or when the request will be refused anyway."""
        if not self.oracle.planning:
            return None
        if kind in (TaskKind.GOTO, TaskKind.DROP):
            point = target
        else:
            obj = self.world.object(name or "")
            known = obj is not None and obj.known and kind is not TaskKind.FIND
            point = obj.position if obj is not None and known else None
        if point is None or self.oracle.has_field(*point):
            return None
        try:
            self._check_target(point)
        except ValueError:
            return None
        return point

    def plan_ahead(self, point: Point) -> None:
        """Compute (and keep) the path field to ``point`` now, outside any control cycle,
        reaching as far as the robot (a field's first sweep is bounded; see ``pathfield``)."""
        field = self.oracle.field_to(*point)
        snap = self._snap
        if field is not None and snap is not None:
            field.grid_distance_to(snap.pose.x_m, snap.pose.y_m)

    def _check_target(self, target: Point) -> None:
        """Raise ``ValueError("target: ...")`` for a point the robot cannot be sent to.

        The world is static, so each point's verdict is kept (people send the robot to the
        same few places over and over; a bounded cache, emptied when full)."""
        if target in self._target_verdicts:
            verdict = self._target_verdicts[target]
        else:
            try:
                self._judge_target(target)
                verdict = None
            except ValueError as exc:
                verdict = str(exc)
            if len(self._target_verdicts) >= _TARGET_CACHE:
                self._target_verdicts.clear()
            self._target_verdicts[target] = verdict
        if verdict is not None:
            raise ValueError(verdict)

    def _judge_target(self, target: Point) -> None:
        x, y = target
        text = f"({x:g}, {y:g})"
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"target: {text} is not a pair of finite numbers")
        w, h = self.world.size_m
        if not self.world.contains(x, y):
            extent = f"{w:g} x {h:g} m" if self.world.origin_m == (0.0, 0.0) else ""
            raise ValueError(
                f"target: {text} is outside the world ({extent or self.world.bounds_text})"
            )
        problem = self.world.cell_problem(x, y)  # a map's occupied or unknown cell
        if problem is not None:
            raise ValueError(f"target: {text} {problem}")
        inside = self.world.clearance(x, y) < ON_WALL_M
        if self.grid is not None and self.grid.is_occupied(x, y):
            inside = True
        if inside:
            raise ValueError(f"target: {text} is inside a wall")
        if self.grid is not None and self.map_known:
            cell = self.grid.nearest_free_cell(x, y)
            if cell is None or math.dist(self.grid.center_of(cell), target) > ARRIVE_M + 0.1:
                raise ValueError(f"target: {text} is too close to a wall for the robot to reach")

    def build_goal(self, spec: TaskSpec, *, validated: bool = False) -> Goal:
        """The goal (``goal.id == spec.id``) and behaviors for a request (see
        :func:`app.behaviors.task_goals.task_goal`); it is validated first unless the caller
        just did (``validated``)."""
        if not validated:
            self.validate(spec)
        goal, drive = task_goal(spec, self.world)
        entry = self._entries[spec.id] = _Entry(spec, weakref.ref(goal), drive)
        if isinstance(drive, SeekDrive):
            self._seeking[spec.id] = entry
        if drive is not None:
            self._drive_task[drive.id] = spec.id
        return goal

    def forget(self, task_ids: Iterable[str]) -> None:
        """Let go of what the library keeps of ended goals (the loop says so as the arbiter
        lets them go; else a sweep every :data:`_FORGET_EVERY` snapshots finds them)."""
        for tid in task_ids:
            self._seeking.pop(tid, None)
            entry = self._entries.pop(tid, None)
            if entry is not None and entry.drive is not None:
                self._drive_task.pop(entry.drive.id, None)

    def standing_goals(self) -> list[Goal]:
        """Always-on goals the loop adds once at start: the safe-avoid reflex."""
        return [Goal("safe-avoid", [SafeAvoid("safe-avoid")], label="safe-avoid")]

    # -- each cycle -----------------------------------------------------------------------
    def snapshot(self, obs: Observation, now: float) -> Snapshot:
        """The cycle's immutable view: observation plus distances and what has been seen."""
        if self.map_source is not None:
            wm = self.map_source.world_map()
            if wm is not None and wm.version != self.map_version:
                self.map_version = wm.version
                self.use_map(wm.world, wm.grid)
        self._learn(obs, now)
        self._cycles += 1
        if self._cycles % _FORGET_EVERY == 0:  # finished goals nobody said: no longer asked about
            self.forget([t for t, e in self._entries.items() if not e.live])
        snap = Snapshot(
            obs=obs,
            now=now,
            oracle=self.oracle,
            max_speed_mps=self.max_speed_mps,
            map_known=self.map_known,
            sightings=dict(self._sightings),
        )
        waiting = int(any(self._targeted(e, snap) for e in self._entries.values()))
        self._snap = Snapshot(
            obs=obs,
            now=now,
            oracle=self.oracle,
            max_speed_mps=self.max_speed_mps,
            map_known=self.map_known,
            sightings=snap.sightings,
            waiting_targets=waiting,
        )
        return self._snap

    def _targeted(self, entry: _Entry, snap: Snapshot) -> bool:
        """Whether this goal would bid for the drive with a known target right now."""
        if not entry.live:
            return False
        drive = entry.drive
        if isinstance(drive, GotoBehavior):
            return drive.when is None or drive.when(snap)
        if isinstance(drive, SeekDrive):
            return not drive.searching(snap) and (drive.when is None or drive.when(snap))
        return False

    def _learn(self, obs: Observation, now: float) -> None:
        for blob in obs.blobs:
            for obj in self.world.objects:
                match = (
                    blob.object == obj.name if blob.object is not None else blob.color == obj.color
                )
                if not match:
                    continue
                pos = blob_position(obs.pose, blob)
                old = self._sightings.get(obj.name)
                if old is not None:
                    g = SIGHTING_GAIN
                    pos = (
                        old.position[0] + g * (pos[0] - old.position[0]),
                        old.position[1] + g * (pos[1] - old.position[1]),
                    )
                self._sightings[obj.name] = Sighting(pos, blob.size, now)

    def estimate(self, spec: TaskSpec, snap: Snapshot) -> float | None:
        """Seconds to finish from here: path length over nominal speed; ``None`` while the
        place of the object is unknown (a search cannot be timed)."""
        if spec.kind not in (TaskKind.GOTO, TaskKind.DROP) and self._target_of(spec, snap) is None:
            return None
        entry = self._entries.get(spec.id)
        if entry is not None and entry.drive is not None:
            return entry.drive.estimate_s(snap)
        target = self._target_of(spec, snap)
        if target is None:
            return 0.0
        d = snap.distance_to(target)
        if not math.isfinite(d):
            d = snap.straight_to(target)
        return d / self.max_speed_mps

    def unlocated(self) -> frozenset[str]:
        """Ids of the tasks (find, and visit/pick of an object not known) whose object the
        robot has not seen yet, as of the last snapshot: their estimate is unknown."""
        snap = self._snap
        return frozenset(
            tid
            for tid, e in self._seeking.items()
            if e.live and (snap is None or self._target_of(e.spec, snap) is None)
        )

    def _target_of(self, spec: TaskSpec, snap: Snapshot) -> Point | None:
        if spec.kind in (TaskKind.GOTO, TaskKind.DROP):
            return spec.target
        obj = self.world.object(spec.object or "")
        if obj is None:
            return None
        seen = snap.sightings.get(obj.name)
        if seen is not None:
            return seen.position
        if obj.known and spec.kind is not TaskKind.FIND:
            return obj.position
        return None

    def path_for(self, task_id: str, snap: Snapshot) -> list[Point] | None:
        """The planned path of a task's drive behavior (for the dashboard), if it has one."""
        entry = self._entries.get(task_id)
        if entry is None or entry.drive is None:
            return None
        return entry.drive.planned_path(snap)

    def sightings(self) -> dict[str, Point]:
        """Where the robot believes the objects it has seen are."""
        return {name: s.position for name, s in self._sightings.items()}

    # -- ABBRA-plus bidding ---------------------------------------------------------------
    def bids_plus(self, behavior_id: str) -> bool:
        """Whether ``behavior_id`` is the drive behavior of a task that bids ``plus``."""
        tid = self._drive_task.get(behavior_id)
        entry = None if tid is None else self._entries.get(tid)
        return entry is not None and entry.spec.bidding == "plus"

    def drive_goal(self, behavior_id: str) -> Point | None:
        """Where a task's drive behavior is going (as of the last snapshot); ``None`` for
        other behaviors and for a search not yet seen."""
        tid = self._drive_task.get(behavior_id)
        entry = None if tid is None else self._entries.get(tid)
        snap = self._snap
        if entry is None or entry.drive is None or snap is None:
            return None
        drive = entry.drive
        if isinstance(drive, GotoBehavior):
            return drive.target
        seen = snap.sightings.get(drive.obj.name)
        return None if seen is None else seen.position

    def travel_s(self, a: Point, b: Point) -> float:
        """Seconds to drive from ``a`` to ``b`` (see :class:`TravelTimes`)."""
        return self.travel.seconds(a, b)

    def travel_matrix(self, points: Sequence[Point]) -> FloatArray:
        """``m[i, j]``: seconds from ``points[i]`` to ``points[j]`` (0 on the diagonal)."""
        return self.travel.matrix(points)

    def install_plus(self, arbiter: Arbiter) -> PlusRule | None:
        """Put plus bidding on ``arbiter``'s drive mutex for the tasks that ask for it."""
        return install_plus(arbiter, self.drive_goal, self.travel_matrix, self.bids_plus)
