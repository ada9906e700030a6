"""Read-only views of the runtime's state as JSON-ready dicts (REST bodies, stream messages).

The shapes are the contract with the dashboard (interfaces.md section 4): ``robot``,
``map``, ``auctions``, ``time``, ``metrics`` and the first ``snapshot`` message. Nothing
here changes state; every number is in metres, radians or seconds.
"""

from __future__ import annotations

import contextlib
import math
from typing import TYPE_CHECKING, Any

from app.robot.driver import DRIVE
from app.runtime.clock import iso, to_wall, wall_now

if TYPE_CHECKING:
    from app.runtime.loop import Runtime

DEFAULT_FOV_RAD = math.radians(60.0)


def _r(v: float | None, nd: int = 4) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return round(v, nd)


class Views:
    def __init__(self, runtime: Runtime) -> None:
        self.rt = runtime
        self._auction_cache: tuple[int, int, dict[str, Any]] | None = None

    # -- robot --------------------------------------------------------------------------
    def robot(self) -> dict[str, Any]:
        rt = self.rt
        obs = rt.last_obs
        result = rt.last_result
        holders = result.holders if result is not None else {}
        resources: dict[str, Any] = {}
        for name in rt.resources:
            held = holders.get(name)
            resources[name] = (
                None
                if held is None
                else {"task": held[0], "behavior": held[1], "label": self.label_of(held[0])}
            )
        path = None
        drive = holders.get(DRIVE)
        if drive is not None and rt.last_snap is not None and drive[0] in rt.tasks:
            try:
                raw = rt.library.path_for(drive[0], rt.last_snap)
                path = None if raw is None else [[_r(x, 3), _r(y, 3)] for x, y in raw]
            except Exception:
                path = None
        status = dict(obs.status) if obs is not None else {}
        fov = status.get("camera_fov_rad", DEFAULT_FOV_RAD)
        try:
            info = rt.driver.info()
        except Exception as exc:
            info = {"error": f"{type(exc).__name__}: {exc}"}
        return {
            "t": _r(rt.now),
            "pose": {
                "x": _r(obs.pose.x_m) if obs else None,
                "y": _r(obs.pose.y_m) if obs else None,
                "heading": _r(obs.pose.heading_rad) if obs else None,
            },
            "velocity": {
                "linear": _r(obs.linear_mps) if obs else 0.0,
                "angular": _r(obs.angular_radps) if obs else 0.0,
            },
            "mode": rt.mode,
            "estop": rt.estopped,
            "fault": rt.fault,
            "resources": resources,
            "driver": {"name": rt.driver.name, "mode": obs.mode.value if obs else None, **info},
            "trail": [list(p) for p in rt.trail],
            "path": path,
            "camera": {
                "pan": _r(obs.camera_pan_rad) if obs else None,
                "fov": _r(float(fov)),
            },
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
                {
                    "color": b.color,
                    "object": b.object,
                    "size": _r(b.size),
                    "bearing": _r(b.bearing_rad),
                }
                for b in obs.blobs
            ],
        }

    def robot_message(self) -> dict[str, Any]:
        return {"type": "robot", **self.robot()}

    # -- map ----------------------------------------------------------------------------
    def map(self) -> dict[str, Any]:
        """Size, walls, objects: ``position`` is where the robot believes it is, or null."""
        rt = self.rt
        world = rt.world
        actual = self._object_positions()
        believed: dict[str, tuple[float, float]] = {}
        sightings = getattr(rt.library, "sightings", None)
        if callable(sightings):
            with contextlib.suppress(Exception):
                believed = dict(sightings())
        obs = rt.last_obs
        holding = obs.holding if obs is not None else None
        objects = []
        for o in world.objects:
            pos: tuple[float, float] | None = None
            if holding == o.name and obs is not None:
                pos = (obs.pose.x_m, obs.pose.y_m)
            elif o.name in believed:
                pos = believed[o.name]
            elif o.known or o.name in rt.seen_objects:
                pos = actual.get(o.name, o.position)
            true_pos = actual.get(o.name)
            objects.append(
                {
                    "name": o.name,
                    "color": o.color,
                    "position": None if pos is None else [_r(pos[0], 3), _r(pos[1], 3)],
                    "known": pos is not None,
                    "portable": o.portable,
                    "held": holding == o.name,
                    "true_position": None
                    if true_pos is None
                    else [_r(true_pos[0], 3), _r(true_pos[1], 3)],
                }
            )
        return {
            "size": [world.width_m, world.height_m],
            "walls": [w.as_list() for w in world.walls],
            "objects": objects,
        }

    def _object_positions(self) -> dict[str, tuple[float, float]]:
        state_fn = getattr(self.rt.driver, "world_state", None)
        if state_fn is None:
            return {}
        try:
            state = state_fn()
        except Exception:
            return {}
        objs = state.get("objects") if isinstance(state, dict) else getattr(state, "objects", None)
        out: dict[str, tuple[float, float]] = {}
        if isinstance(objs, dict):
            items = [{"name": k, "position": v} for k, v in objs.items()]
        else:
            items = list(objs or [])
        for item in items:
            if isinstance(item, dict):
                name, pos = item.get("name"), item.get("position")
            else:
                name, pos = getattr(item, "name", None), getattr(item, "position", None)
            if isinstance(name, str) and pos is not None:
                try:
                    out[name] = (float(pos[0]), float(pos[1]))
                except (TypeError, ValueError, IndexError):
                    continue
        return out

    # -- auctions -----------------------------------------------------------------------
    def label_of(self, task_id: str | None) -> str | None:
        if task_id is None:
            return None
        record = self.rt.tasks.active(task_id) or self.rt.tasks.get(task_id)
        if record is not None:
            return record.spec.label
        goal = self.rt.standing.get(task_id)
        return goal.label if goal is not None else task_id

    def auctions(self, limit: int | None = None) -> dict[str, Any]:
        """Per resource: winner and every bid (the ``limit`` highest levels when given)."""
        rt = self.rt
        key = (rt.cycles, limit or 0)
        if self._auction_cache is not None and self._auction_cache[:2] == key:
            return self._auction_cache[2]
        out: dict[str, Any] = {}
        result = rt.last_result
        for name in rt.resources:
            record = result.auctions.get(name) if result is not None else None
            if record is None:
                out[name] = {
                    "resource": name, "t": None, "winner": None, "winner_task": None,
                    "winner_label": None, "bids": [],
                }  # fmt: skip
                continue
            bids = list(record.bids)
            if limit is not None and len(bids) > limit:
                bids = sorted(bids, key=lambda b: b.level, reverse=True)[:limit]
            rows = []
            for b in bids:
                row = b.to_dict()
                row["label"] = self.label_of(b.task)
                row["level"] = _r(b.level, 6)
                rows.append(row)
            out[name] = {
                "resource": name,
                "t": _r(record.t),
                "winner": record.winner,
                "winner_task": record.winner_task,
                "winner_label": self.label_of(record.winner_task),
                "bids": rows,
                "bid_count": len(record.bids),
            }
        self._auction_cache = (key[0], key[1], out)
        return out

    def auction_message(self, limit: int | None = None) -> dict[str, Any]:
        return {"type": "auction", "t": _r(self.rt.now), "auctions": self.auctions(limit)}

    # -- time, metrics, snapshot --------------------------------------------------------
    def time(self) -> dict[str, Any]:
        rt = self.rt
        now = rt.now
        return {
            "t": _r(now),
            "now": iso(to_wall(rt.clock, now)),
            "epoch": iso(rt.clock.epoch),
            "wall": iso(wall_now()),
            "speed": rt.settings.speed,
            "rate_hz": rt.settings.rate_hz,
            "period_s": rt.period_s,
            "cycles": rt.cycles,
        }

    def metrics_message(self) -> dict[str, Any]:
        rt = self.rt
        return {
            "type": "metrics",
            "t": _r(rt.now),
            **rt.metrics.summary(),
            "active_tasks": rt.tasks.active_count,
            "clients": len(rt.hub),
            "dropped": rt.hub.dropped,
        }

    def snapshot_message(self, finished_limit: int = 200) -> dict[str, Any]:
        rt = self.rt
        now = rt.now
        return {
            "type": "snapshot",
            "t": _r(now),
            "time": self.time(),
            "robot": self.robot(),
            "map": self.map(),
            "tasks": [r.public(now) for r in rt.tasks.recent(finished_limit)],
            "auctions": self.auctions(limit=100),
            "metrics": self.metrics_message(),
        }
