"""JSON views of a :class:`~app.runtime.state.CycleState`: REST bodies and stream messages.

Pure functions: each takes a published state (and the static world, clock, settings where
it needs them) and returns a JSON-ready dict; none changes anything, so any thread may call
them on any state. The shapes are the contract with the dashboard (``robot``, ``map``,
``auctions``, ``time``, ``metrics``, ``task`` and the first ``snapshot`` message); every
number is in metres, radians or seconds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from app.clock import Clock, iso, to_wall, wall_now
from app.robot.world import World
from app.runtime.state import CycleState, TaskEvent
from app.settings import Settings

DEFAULT_FOV_RAD = math.radians(60.0)
SNAPSHOT_FINISHED = 200


def _r(v: float | None, nd: int = 4) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return round(v, nd)


def _xy(p: tuple[float, float] | None) -> list[float | None] | None:
    return None if p is None else [_r(p[0], 3), _r(p[1], 3)]


def robot(state: CycleState, resources: list[str]) -> dict[str, Any]:
    obs = state.obs
    holders = {name: state.holders.get(name) for name in resources}
    out_resources = {
        name: None if h is None else {"task": h[0], "behavior": h[1], "label": state.label_of(h[0])}
        for name, h in holders.items()
    }
    path = None if state.path is None else [_xy(p) for p in state.path]
    fov = (obs.status if obs is not None else {}).get("camera_fov_rad", DEFAULT_FOV_RAD)
    driver = {**state.driver, "mode": obs.mode.value if obs else None}
    return {
        "t": _r(state.clock_t),
        "pose": {
            "x": _r(obs.pose.x_m) if obs else None,
            "y": _r(obs.pose.y_m) if obs else None,
            "heading": _r(obs.pose.heading_rad) if obs else None,
        },
        "velocity": {
            "linear": _r(obs.linear_mps) if obs else 0.0,
            "angular": _r(obs.angular_radps) if obs else 0.0,
        },
        "mode": state.mode,
        "estop": state.estop,
        "fault": state.fault,
        "resources": out_resources,
        "driver": driver,
        "trail": [list(p) for p in state.trail],
        "path": path,
        "camera": {"pan": _r(obs.camera_pan_rad) if obs else None, "fov": _r(float(fov))},
        "holding": obs.holding if obs else None,
        "ranges": None
        if obs is None
        else {
            "angles": [_r(a, 3) for a in obs.ranges.angles_rad],
            "ranges": [_r(r, 3) for r in obs.ranges.ranges_m],
            "max": obs.ranges.max_range_m,
        },
        "blobs": []
        if obs is None
        else [
            {"color": b.color, "object": b.object, "size": _r(b.size), "bearing": _r(b.bearing_rad)}
            for b in obs.blobs
        ],
    }


#: Metres per cell of the raster a world of walls is planned on (``GridMap.from_world``).
WALL_WORLD_RESOLUTION_M = 0.1
#: Where the dashboard fetches a map world's picture (``GET /api/v1/map/image.png``, also
#: ``/api/v1/map/image``), relative to the page, as the dashboard asked.
MAP_IMAGE_PATH = "api/v1/map/image.png"


def world_map(state: CycleState, world: World, walls: bool = True) -> dict[str, Any]:
    """Size, walls, objects (``position``: where the robot believes it is, or null), the
    frame (``origin``, ``resolution``) and ``grid`` (the map's picture, null for a world of
    walls): docs/maps.md. ``walls=False`` leaves the walls out (a map world's are its picture)."""
    obs = state.obs
    holding = obs.holding if obs is not None else None
    objects = []
    for o in world.objects:
        pos: tuple[float, float] | None = None
        if holding == o.name and obs is not None:
            pos = (obs.pose.x_m, obs.pose.y_m)
        elif o.name in state.sightings:
            pos = state.sightings[o.name]
        elif o.known or o.name in state.seen:
            pos = state.objects.get(o.name, o.position)
        objects.append(
            {
                "name": o.name,
                "color": o.color,
                "position": _xy(pos),
                "known": pos is not None,
                "portable": o.portable,
                "held": holding == o.name,
                "true_position": _xy(state.objects.get(o.name)),
            }
        )
    occ = world.occupancy
    grid: dict[str, Any] | None = None
    if occ is not None:
        rows, cols = occ.shape
        grid = {"image": MAP_IMAGE_PATH, "width": cols, "height": rows}
        grid.update(free=254, occupied=0, unknown=205)  # map_saver's grey levels
    return {
        "size": [world.width_m, world.height_m],
        "walls": [w.as_list() for w in world.walls] if walls else [],
        "objects": objects,
        "origin": [world.origin_m[0], world.origin_m[1]],
        "resolution": WALL_WORLD_RESOLUTION_M if occ is None else occ.resolution_m,
        "grid": grid,
    }


def auctions(state: CycleState, resources: list[str], limit: int | None = None) -> dict[str, Any]:
    """Per resource: winner and every bid (the ``limit`` highest levels when given)."""
    out: dict[str, Any] = {}
    for name in resources:
        record = state.auctions.get(name)
        if record is None:
            out[name] = {
                "resource": name, "t": None, "winner": None, "winner_task": None,
                "winner_label": None, "bids": [], "bid_count": 0,
            }  # fmt: skip
            continue
        bids = record.bids if limit is None or len(record.bids) <= limit else record.bids.top(limit)
        rows = [
            {**b.to_dict(), "label": state.label_of(b.task), "level": _r(b.level, 6)} for b in bids
        ]
        out[name] = {
            "resource": name,
            "t": _r(record.t),
            "winner": record.winner,
            "winner_task": record.winner_task,
            "winner_label": state.label_of(record.winner_task),
            "bids": rows,
            "bid_count": record.bid_count,
        }
    return out


def auction_message(state: CycleState, resources: list[str]) -> dict[str, Any]:
    return {"type": "auction", "t": _r(state.clock_t), "auctions": auctions(state, resources, 100)}


def task_message(state: CycleState, item: TaskEvent) -> dict[str, Any]:
    task = state.public(item.task)
    return {"type": "task", "t": _r(state.clock_t), "event": item.event, "task": task}


def time_view(state: CycleState, clock: Clock, settings: Settings) -> dict[str, Any]:
    now = state.clock_t
    return {
        "t": _r(now),
        "now": iso(to_wall(clock, now)),
        "epoch": iso(clock.epoch),
        "wall": iso(wall_now()),
        "speed": settings.speed,
        "rate_hz": round(1.0 / state.period_s, 6),
        "period_s": state.period_s,
        "cycles": state.cycle,
    }


def metrics_message(
    state: CycleState, summary: Mapping[str, Any], clients: int, dropped: int
) -> dict[str, Any]:
    return {
        "type": "metrics",
        "t": _r(state.clock_t),
        **summary,
        "active_tasks": len(state.tasks),
        "clients": clients,
        "dropped": dropped,
    }


def snapshot_message(
    state: CycleState,
    *,
    world: World,
    resources: list[str],
    clock: Clock,
    settings: Settings,
    summary: Mapping[str, Any],
    clients: int,
    dropped: int,
) -> dict[str, Any]:
    """The first message a stream client gets: everything, as of ``state`` (the unfinished
    tasks and the latest :data:`SNAPSHOT_FINISHED` finished ones)."""
    finished = list(state.recent.values())[-SNAPSHOT_FINISHED:]
    tasks = sorted([*state.tasks.values(), *finished], key=lambda r: r.ord)
    return {
        "type": "snapshot",
        "t": _r(state.clock_t),
        "time": time_view(state, clock, settings),
        "robot": robot(state, resources),
        "map": world_map(state, world, walls=world.occupancy is None),
        "tasks": [state.public(r) for r in tasks],
        "auctions": auctions(state, resources, 100),
        "metrics": metrics_message(state, summary, clients, dropped),
    }
