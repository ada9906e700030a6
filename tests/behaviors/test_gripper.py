"""Pick and drop, the paper's conflicting goals: each bids only when its action changes the
gripper's state, so they never oscillate."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.behaviors import Grip, Library, Release
from app.robot.driver import Observation, Pose
from app.robot.world import World, WorldObject
from app.scenarios.loader import load_scenario
from app.scenarios.runner import run_scenario
from app.tasks import TaskKind
from tests.behaviors.helpers import spec

DATA = Path(__file__).resolve().parents[1] / "scenarios" / "data"


def lib() -> Library:
    objs = [WorldObject("ball", "red", (3.0, 2.0), known=True)]
    return Library(World.build((10.0, 8.0), [], objs), map_known=False)


def at(x: float, holding: str | None) -> Observation:
    return Observation(t_s=0.0, pose=Pose(x, 2.0, 0.0), holding=holding)


def leaves(library: Library, kind: TaskKind, **kw: object) -> list[object]:
    goal = library.build_goal(spec("t", kind, **kw))
    return [b for _, b in goal.leaves()]


def test_grip_bids_only_with_an_empty_gripper_and_the_object_in_reach() -> None:
    library = lib()
    grip = next(b for b in leaves(library, TaskKind.PICK, object="ball") if isinstance(b, Grip))
    assert grip.offer(library.snapshot(at(1.0, None), 0.0), 0.0) is None  # out of reach
    assert grip.offer(library.snapshot(at(2.7, "cup"), 0.0), 0.0) is None  # hand full
    offer = grip.offer(library.snapshot(at(2.7, None), 0.0), 0.0)
    assert offer is not None and offer.metrics[0].kind == "gripper"


def test_release_bids_only_holding_something_at_the_drop_place() -> None:
    library = lib()
    drop = leaves(library, TaskKind.DROP, target=(6.0, 2.0))
    release = next(b for b in drop if isinstance(b, Release))
    assert release.offer(library.snapshot(at(6.0, None), 0.0), 0.0) is None
    assert release.offer(library.snapshot(at(3.0, "ball"), 0.0), 0.0) is None
    assert release.offer(library.snapshot(at(6.0, "ball"), 0.0), 0.0) is not None


@pytest.mark.parametrize(
    ("file", "order"),
    [
        ("pick-drop.toml", ["pick-ball", "drop-ball", "pick-cup"]),
        ("conflict.toml", ["drop-ball", "pick-cup"]),
    ],
)
def test_pick_and_drop_never_oscillate(file: str, order: list[str]) -> None:
    result = run_scenario(load_scenario(str(DATA / file)))
    assert result.order == order
    gripper = [e for e in result.timeline if e["resource"] == "gripper" and e["task"]]
    # one award per pick and per drop, in order: grip, release, (grip)
    assert [e["behavior"] for e in gripper] == ["grip" if "pick" in x else "release" for x in order]
