"""Scenario files (TOML, the format in DESIGN.md): parse and check them, field by field.

:func:`load_scenario` accepts a bundled name (``paper-2.2``) or a path, and returns a frozen
:class:`Scenario`. Any problem raises :class:`ScenarioError` whose message starts with the
field's path, e.g. ``tasks[2].deadline_s: must be a positive number``; the command line turns
it into exit status 2.

Beyond DESIGN.md's fields (all supported), a few optional extensions:

* top level ``deadline_reading = "finish" | "start"`` (default ``finish``): whether deadlines
  bound the finish (phase 3) or the start of a task (the paper's phase-2 "how long until the
  behavior must start"); a task may override it with its own ``reading``;
* top level ``control_period_s`` (default 0.1) and ``description``;
* top level ``bidding = "paper" | "plus"`` (default ``paper``: eqs. 5-7 as published;
  ``plus``: ABBRA-plus, :mod:`app.behaviors.plus_lookahead`), which a task may override with its own
  ``bidding`` (and ``abbra scenario run --bidding`` overrides for every task);
* ``[world] map = "FILE.yaml"`` instead of ``size``/``walls``: a ROS map file, in its own
  frame (:mod:`app.scenarios.world_spec`); then ``[robot] pose`` defaults to the free cell
  nearest (0, 0);
* ``[[objects]]`` ``known = true`` (its position is known to the robot: a visit goes straight
  there), ``portable`` and ``radius``.

Unknown keys are reported as warnings (``Scenario.warnings``), not errors.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from app.robot.occupancy import OccupancyMap
from app.scenarios.fields import (
    ScenarioError,
    _bool,
    _choice,
    _number,
    _numbers,
    _string,
    _table,
    _unknown,
)
from app.scenarios.world_spec import parse_world
from app.tasks import TaskKind

Point = tuple[float, float]

TOP_KEYS = {
    "name", "seed", "duration_s", "map_known", "late_policy", "world", "robot", "objects",
    "tasks", "expect", "deadline_reading", "control_period_s", "description", "bidding",
}  # fmt: skip
TASK_KEYS = {
    "label", "kind", "target", "object", "at_s", "after", "deadline_s", "constraint",
    "reading", "id", "bidding",
}  # fmt: skip


#: The bidding modes (``TaskSpec.bidding``).
BIDDINGS = ("paper", "plus")

#: Control period of scenario runs unless the file sets ``control_period_s``: 10 cycles per
#: simulated second keeps a 900 s run to a few seconds of wall time.
DEFAULT_PERIOD_S = 0.1


@dataclass(frozen=True, slots=True)
class ObjectDef:
    name: str
    color: str
    position: Point
    known: bool = False
    portable: bool = True
    radius_m: float = 0.15


@dataclass(frozen=True, slots=True)
class TaskDef:
    label: str
    kind: TaskKind
    target: Point | None = None
    object: str | None = None
    at_s: float = 0.0
    after: str | None = None
    deadline_s: float | None = None
    constraint: str = "critical"
    reading: str = "finish"
    bidding: str | None = None
    """``paper`` or ``plus``; ``None``: the scenario's ``bidding``."""


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    seed: int
    duration_s: float
    map_known: bool
    late_policy: str
    size_m: tuple[float, float]
    walls: tuple[tuple[float, float, float, float], ...]
    pose: tuple[float, float, float]
    max_speed_mps: float
    holding: str | None
    objects: tuple[ObjectDef, ...]
    tasks: tuple[TaskDef, ...]
    expect_order: tuple[str, ...] | None = None
    expect_missed: tuple[str, ...] | None = None
    control_period_s: float = DEFAULT_PERIOD_S
    description: str = ""
    bidding: str = "paper"
    """How tasks without their own ``bidding`` bid: ``paper`` or ``plus``."""
    source: str = ""
    warnings: tuple[str, ...] = field(default=())
    origin_m: tuple[float, float] = (0.0, 0.0)
    """The world's lower-left corner (a map file's ``origin``)."""
    map_path: str | None = None
    """``[world] map``, resolved against the scenario's folder."""
    occupancy: OccupancyMap | None = field(default=None, compare=False, repr=False)


# -- the scenario --------------------------------------------------------------------------


def bundled_names() -> list[str]:
    """Names of the scenarios shipped with the package, sorted naturally."""
    root = resources.files("app.scenarios")
    names = [p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")]
    return sorted(names, key=_natural)


def _natural(name: str) -> list[Any]:
    import re

    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]


def resolve(name_or_path: str) -> tuple[str, str]:
    """(text, source) of a bundled scenario name or a file path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        try:
            return path.read_text(encoding="utf-8"), str(path)
        except OSError as exc:
            raise ScenarioError(f"{name_or_path}: cannot read the file ({exc.strerror})") from exc
    root = resources.files("app.scenarios")
    res = root.joinpath(f"{name_or_path}.toml")
    if res.is_file():
        return res.read_text(encoding="utf-8"), f"bundled:{name_or_path}"
    known = ", ".join(bundled_names())
    raise ScenarioError(
        f"{name_or_path}: no such scenario file or bundled scenario (bundled: {known})"
    )


def load_scenario(name_or_path: str) -> Scenario:
    text, source = resolve(name_or_path)
    return parse_scenario(text, source)


def parse_scenario(text: str, source: str = "") -> Scenario:
    """A scenario from TOML text; ``source`` (a file path, or ``bundled:NAME``) is where a
    ``[world] map`` path is relative to (the working folder otherwise)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source or '<string>'}: not valid TOML ({exc})") from exc
    warnings: list[str] = []
    _unknown(raw, TOP_KEYS, "", warnings)
    if "name" not in raw:
        raise ScenarioError("name: is required")
    name = _string(raw["name"], "name")
    seed_v = raw.get("seed", 0)
    if isinstance(seed_v, bool) or not isinstance(seed_v, int):
        raise ScenarioError("seed: must be an integer")
    duration = _number(raw.get("duration_s", 900.0), "duration_s", positive=True)
    map_known = _bool(raw.get("map_known", True), "map_known")
    late = _choice(raw.get("late_policy", "drop"), "late_policy", ("drop", "escalate"))
    reading = _choice(
        raw.get("deadline_reading", "finish"), "deadline_reading", ("finish", "start")
    )
    period = _number(
        raw.get("control_period_s", DEFAULT_PERIOD_S), "control_period_s", positive=True
    )
    if period > 1.0:
        raise ScenarioError("control_period_s: must be at most 1 s")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description: must be a string")
    bidding = _choice(raw.get("bidding", "paper"), "bidding", BIDDINGS)

    world = parse_world(_table(raw.get("world", {}), "world"), source, warnings)
    robot = _table(raw.get("robot", {}), "robot")
    _unknown(robot, {"pose", "max_speed", "holding"}, "robot.", warnings)
    if "pose" in robot:
        px, py, ph = _numbers(robot["pose"], "robot.pose", 3)
        world.check_point(px, py, "robot.pose", free=True)
    else:
        px, py, ph = world.default_pose()
    speed = _number(robot.get("max_speed", 1.0), "robot.max_speed", positive=True)
    holding = robot.get("holding")
    if holding is not None:
        holding = _string(holding, "robot.holding")

    objects_v = raw.get("objects", [])
    if not isinstance(objects_v, list):
        raise ScenarioError("objects: must be an array of tables ([[objects]])")
    objects: list[ObjectDef] = []
    for i, o in enumerate(objects_v):
        where = f"objects[{i}]"
        o = _table(o, where)
        _unknown(o, {"name", "color", "position", "known", "portable", "radius"}, f"{where}.",
                 warnings)  # fmt: skip
        oname = _string(o.get("name"), f"{where}.name")
        if any(x.name == oname for x in objects):
            raise ScenarioError(f"{where}.name: {oname!r} is used by another object")
        color = _string(o.get("color", oname), f"{where}.color")
        if "position" not in o:
            raise ScenarioError(f"{where}.position: is required ([x, y])")
        ox, oy = _numbers(o["position"], f"{where}.position", 2)
        world.check_point(ox, oy, f"{where}.position")
        objects.append(
            ObjectDef(
                oname,
                color,
                (ox, oy),
                known=_bool(o.get("known", False), f"{where}.known"),
                portable=_bool(o.get("portable", True), f"{where}.portable"),
                radius_m=_number(o.get("radius", 0.15), f"{where}.radius", positive=True),
            )
        )
    if holding is not None and not any(o.name == holding for o in objects):
        raise ScenarioError(f"robot.holding: no object named {holding!r}")

    tasks = _tasks(raw.get("tasks", []), objects, reading, warnings)
    expect_order, expect_missed = _expect(raw.get("expect"), tasks, warnings)
    return Scenario(
        name=name,
        seed=int(seed_v),
        duration_s=duration,
        map_known=map_known,
        late_policy=late,
        size_m=world.size_m,
        walls=world.walls,
        origin_m=world.origin_m,
        map_path=world.map_path,
        occupancy=world.occupancy,
        pose=(px, py, ph),
        max_speed_mps=speed,
        holding=holding,
        objects=tuple(objects),
        tasks=tuple(tasks),
        expect_order=expect_order,
        expect_missed=expect_missed,
        control_period_s=period,
        description=description,
        bidding=bidding,
        source="",
        warnings=tuple(warnings),
    )


def _tasks(
    tasks_v: Any, objects: list[ObjectDef], reading: str, warnings: list[str]
) -> list[TaskDef]:
    if not isinstance(tasks_v, list):
        raise ScenarioError("tasks: must be an array of tables ([[tasks]])")
    out: list[TaskDef] = []
    kinds = tuple(k.value for k in TaskKind)
    names = {o.name for o in objects}
    for i, t in enumerate(tasks_v):
        where = f"tasks[{i}]"
        t = _table(t, where)
        _unknown(t, TASK_KEYS, f"{where}.", warnings)
        label_v = t.get("label", t.get("id"))
        if label_v is None:
            raise ScenarioError(f"{where}.label: is required")
        label = _string(str(label_v) if isinstance(label_v, int) else label_v, f"{where}.label")
        if any(x.label == label for x in out):
            raise ScenarioError(f"{where}.label: {label!r} is used by another task")
        if "kind" not in t:
            raise ScenarioError(f"{where}.kind: is required ({', '.join(kinds)})")
        kind = TaskKind(_choice(t["kind"], f"{where}.kind", kinds))
        target: Point | None = None
        obj: str | None = None
        if kind in (TaskKind.GOTO, TaskKind.DROP):
            if "target" not in t:
                raise ScenarioError(f"{where}.target: is required for kind {kind.value!r}")
            tx, ty = _numbers(t["target"], f"{where}.target", 2)
            target = (tx, ty)
        else:
            if "object" not in t:
                raise ScenarioError(f"{where}.object: is required for kind {kind.value!r}")
            obj = _string(t["object"], f"{where}.object")
            if obj not in names:
                known = ", ".join(sorted(names)) or "none"
                raise ScenarioError(f"{where}.object: no object named {obj!r} (known: {known})")
        at_s = _number(t.get("at_s", 0.0), f"{where}.at_s", nonneg=True)
        after = t.get("after")
        if after is not None:
            after = _string(str(after) if isinstance(after, int) else after, f"{where}.after")
            if after == label:
                raise ScenarioError(f"{where}.after: a task cannot wait for itself")
        deadline = t.get("deadline_s")
        if deadline is not None:
            deadline = _number(deadline, f"{where}.deadline_s", positive=True)
        constraint = _choice(
            t.get("constraint", "critical"), f"{where}.constraint", ("critical", "preferred")
        )
        task_reading = _choice(t.get("reading", reading), f"{where}.reading", ("finish", "start"))
        task_bidding = t.get("bidding")
        if task_bidding is not None:
            task_bidding = _choice(task_bidding, f"{where}.bidding", BIDDINGS)
        out.append(
            TaskDef(
                label, kind, target, obj, at_s, after, deadline, constraint, task_reading,
                task_bidding,
            )
        )  # fmt: skip
    labels = {t.label for t in out}
    for i, t in enumerate(out):
        if t.after is not None and t.after not in labels:
            raise ScenarioError(f"tasks[{i}].after: no task labelled {t.after!r}")
    for i, t in enumerate(out):  # no waiting cycles
        seen, cur = {t.label}, t
        while cur.after is not None:
            nxt = next(x for x in out if x.label == cur.after)
            if nxt.label in seen:
                raise ScenarioError(f"tasks[{i}].after: waits on itself through {cur.after!r}")
            seen.add(nxt.label)
            cur = nxt
    return out


def _expect(
    v: Any, tasks: list[TaskDef], warnings: list[str]
) -> tuple[tuple[str, ...] | None, tuple[str, ...] | None]:
    if v is None:
        return None, None
    e = _table(v, "expect")
    _unknown(e, {"order", "missed"}, "expect.", warnings)
    labels = {t.label for t in tasks}
    result: list[tuple[str, ...] | None] = []
    for key in ("order", "missed"):
        items = e.get(key)
        if items is None:
            result.append(None)
            continue
        if not isinstance(items, list):
            raise ScenarioError(f"expect.{key}: must be a list of task labels")
        out = []
        for i, x in enumerate(items):
            s = _string(str(x) if isinstance(x, int) else x, f"expect.{key}[{i}]")
            if s not in labels:
                raise ScenarioError(f"expect.{key}[{i}]: no task labelled {s!r}")
            out.append(s)
        result.append(tuple(out))
    return result[0], result[1]
