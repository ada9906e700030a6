"""find: camera and drive children; how the search bids unseen, seen far, and seen close."""

from __future__ import annotations

import math

from app.arbiter import Arbiter, ParallelBehavior
from app.behaviors import CenterCamera, Library, SeekDrive
from app.robot.driver import Blob, CameraCommand, Observation, Pose
from app.robot.world import World, WorldObject
from app.tasks import TaskKind
from tests.behaviors.helpers import spec


def world() -> World:
    return World.build((20.0, 15.0), [], [WorldObject("green", "green", (10.0, 2.0))])


def obs(t: float = 0.0, blobs: tuple[Blob, ...] = (), pan: float = 0.0) -> Observation:
    return Observation(t_s=t, pose=Pose(2.0, 2.0, 0.0), blobs=blobs, camera_pan_rad=pan)


def green_blob(distance_m: float) -> Blob:
    return Blob("green", 0.01 / distance_m**2, 0.0, 0.0, object="green", distance_m=distance_m)


def children(lib: Library, deadline: float | None = None) -> tuple[SeekDrive, CenterCamera]:
    goal = lib.build_goal(spec("g", TaskKind.FIND, object="green", deadline_t=deadline))
    (parallel,) = goal.behaviors
    assert isinstance(parallel, ParallelBehavior)
    leaves = [b for child in parallel.children for _, b in child.leaves()]
    drive = next(b for b in leaves if isinstance(b, SeekDrive))
    camera = next(b for b in leaves if isinstance(b, CenterCamera))
    assert {drive.resource, camera.resource} == {"drive", "camera"}
    return drive, camera


def test_find_is_an_abstract_behavior_on_camera_and_drive() -> None:
    lib = Library(world(), map_known=False)
    assert lib.resources_for(TaskKind.FIND) == frozenset({"drive", "camera"})
    drive, camera = children(lib)
    assert drive.id != camera.id


def test_unseen_find_without_deadline_sits_out_while_a_known_goal_waits() -> None:
    lib = Library(world(), map_known=False)
    drive, _ = children(lib)
    waiting = lib.build_goal(spec("a", target=(5.0, 5.0)))
    assert lib.snapshot(obs(), 0.0).waiting_targets == 1
    assert drive.offer(lib.snapshot(obs(), 0.0), 0.0) is None
    del waiting  # a goal nobody holds any more (never added, or forgotten) no longer counts
    assert lib.snapshot(obs(), 0.1).waiting_targets == 0
    assert drive.offer(lib.snapshot(obs(), 0.1), 0.1) is not None


def test_unseen_find_without_deadline_wanders_when_nothing_else_bids() -> None:
    lib = Library(world(), map_known=False)
    drive, _ = children(lib)
    snap = lib.snapshot(obs(), 0.0)
    offer = drive.offer(snap, 0.0)
    assert offer is not None
    assert [(m.kind, m.value) for m in offer.metrics] == [("blob_size", 0.0)]
    cmd = drive.command(snap, 0.0)
    assert cmd.linear_mps > 0 or cmd.angular_radps != 0


def test_unseen_find_with_deadline_bids_only_its_deadline() -> None:
    lib = Library(world(), map_known=False)
    drive, _ = children(lib, deadline=30.0)
    lib.build_goal(spec("a", target=(5.0, 5.0)))
    offer = drive.offer(lib.snapshot(obs(), 0.0), 0.0)
    assert offer is not None and list(offer.metrics) == []


def test_seen_far_is_a_location_bid_by_distance_close_adds_blob_size() -> None:
    lib = Library(world(), map_known=False)
    drive, _ = children(lib)
    far = drive.offer(lib.snapshot(obs(0.0, (green_blob(8.0),)), 0.0), 0.0)
    assert far is not None and [m.kind for m in far.metrics] == ["distance"]
    assert far.metrics[0].value == 8.0 or math.isclose(far.metrics[0].value, 8.0, abs_tol=0.5)
    close = drive.offer(lib.snapshot(obs(1.0, (green_blob(3.0),)), 1.0), 1.0)
    assert close is not None and [m.kind for m in close.metrics] == ["distance", "blob_size"]
    assert close.metrics[1].better == "higher"


def test_camera_pans_to_scan_while_unseen_and_centres_on_the_blob() -> None:
    lib = Library(world(), map_known=False)
    _, camera = children(lib)
    first = camera.command(lib.snapshot(obs(pan=0.0), 0.0), 0.0)
    assert isinstance(first, CameraCommand) and abs(first.pan_rad) > 1.0
    flipped = camera.command(lib.snapshot(obs(pan=first.pan_rad), 0.1), 0.1)
    assert flipped.pan_rad == -first.pan_rad
    blob = Blob("green", 0.01, 0.4, -0.5, object="green", distance_m=4.0)
    aim = camera.command(lib.snapshot(obs(0.2, (blob,)), 0.2), 0.2)
    assert aim.pan_rad == 0.4
    offer = camera.offer(lib.snapshot(obs(0.3, (blob,)), 0.3), 0.3)
    assert offer is not None and offer.metrics[0].kind == "blob_size"


def test_camera_and_drive_children_win_their_own_mutexes_in_one_step() -> None:
    lib = Library(world(), map_known=False)
    arb = Arbiter()
    arb.add(lib.build_goal(spec("g", TaskKind.FIND, object="green")))
    arb.add(lib.build_goal(spec("a", target=(5.0, 5.0))))
    res = arb.step(lib.snapshot(obs(), 0.0), 0.0)
    assert res.holders["camera"] == ("g", "g:camera")
    assert res.holders["drive"] == ("a", "a:goto")
