"""Behaviors on the ``gripper``: pick an object up, put it down (the paper's conflicting goals).

Picking closes the gripper, dropping opens it: two goals that want opposite things from one
actuator. Naive bidding (each always asking for the gripper) makes them take turns forever.
Here each bids only while its action would change the gripper's *state* usefully, with the
state metric ``gripper`` (higher is better):

* :class:`Grip` bids while the gripper is empty and its object is within reach;
* :class:`Release` bids while the gripper holds something and the robot is at the drop place.

The two conditions exclude each other (empty vs holding), a completed goal retires its
behaviors, so a pick can never undo a drop or the other way round: no oscillation.
"""

from __future__ import annotations

from collections.abc import Callable

from app.arbiter import Behavior, Metric, Offer
from app.behaviors.snapshot import Snapshot
from app.robot.driver import GRIPPER, GripperCommand

Point = tuple[float, float]

#: How close (robot centre to object centre) the gripper can take hold of an object.
REACH_M = 0.6


class Grip(Behavior):
    """Close the gripper on ``object`` when it is within reach and the gripper is empty."""

    def __init__(
        self,
        id: str,
        object: str,
        position: Callable[[Snapshot], Point | None],
        *,
        reach_m: float = REACH_M,
    ) -> None:
        super().__init__(id, GRIPPER, kind="grip")
        self.object = object
        self.position = position
        self.reach_m = reach_m

    def in_reach(self, snapshot: Snapshot) -> bool:
        where = self.position(snapshot)
        return where is not None and snapshot.straight_to(where) <= self.reach_m

    def offer(self, snapshot: Snapshot, now: float) -> Offer | None:
        if snapshot.holding is not None or not self.in_reach(snapshot):
            return None
        return Offer([Metric("gripper", 1.0, "higher")], time_left=0.0)

    def command(self, snapshot: Snapshot, now: float) -> GripperCommand:
        return GripperCommand("grip", self.object)

    def done(self, snapshot: Snapshot, now: float) -> bool:
        return snapshot.holding == self.object


class Release(Behavior):
    """Open the gripper at ``target`` while it holds something."""

    def __init__(self, id: str, target: Point, *, arrive_m: float = 0.45) -> None:
        super().__init__(id, GRIPPER, kind="release")
        self.target = target
        self.arrive_m = arrive_m
        self.released: str | None = None
        self._commanded = False

    def at_target(self, snapshot: Snapshot) -> bool:
        return snapshot.straight_to(self.target) <= self.arrive_m

    def offer(self, snapshot: Snapshot, now: float) -> Offer | None:
        if snapshot.holding is None or not self.at_target(snapshot):
            return None
        return Offer([Metric("gripper", 1.0, "higher")], time_left=0.0)

    def command(self, snapshot: Snapshot, now: float) -> GripperCommand:
        self._commanded = True
        self.released = snapshot.holding
        return GripperCommand("release")

    def done(self, snapshot: Snapshot, now: float) -> bool:
        return self._commanded and snapshot.holding is None and self.at_target(snapshot)
