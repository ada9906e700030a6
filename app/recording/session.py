"""Recorders put together: a file for a scenario run, a rotating directory for a server.

:func:`world_map` draws a :class:`~app.robot.world.World` as the ``/map`` message;
:func:`scenario_recorder` writes one file and never drops a cycle (simulated time waits
for the writer); :func:`directory_recorder` rotates files and drops rather than delay the
loop.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from app.recording.capture import to_frame
from app.recording.frame import Message, map_message
from app.recording.writer import McapFile, Recorder, RotatingMcap, Sink
from app.robot.world import World


def world_map(world: World, t: float = 0.0) -> Message:
    walls = [w.as_list() for w in world.all_walls()]
    objects = [(o.name, o.color, o.position) for o in world.objects]
    return map_message(walls, objects, t)[1]


def scenario_recorder(path: str | Path, world: World, extra: Sequence[Sink] = ()) -> Recorder:
    rec = Recorder([McapFile(path), *extra], convert=to_frame, lossless=True)
    rec.set_map(world_map(world))
    return rec


def directory_recorder(
    directory: str | Path, world: World, *, max_bytes: int, max_s: float, t: float = 0.0
) -> Recorder:
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    sink = RotatingMcap(directory, stamp=stamp, max_bytes=max_bytes, max_s=max_s)
    rec = Recorder([sink], convert=to_frame)
    rec.set_map(world_map(world, t), t)
    return rec
