"""``/api/v1/robot``: the robot's state, and the emergency stop and its release.

The emergency stop is not rate-limited (it must always get through) and acts at once: the
loop thread handles it as soon as it arrives (zero velocity in the command itself), and
every cycle writes zero velocity until ``release``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.deps import Authorized, Mutating, ShellDep
from app.api.schemas import RobotOut
from app.runtime import views
from app.runtime.commands import EStop, Release

router = APIRouter(prefix="/robot", tags=["robot"])


@router.get("", response_model=RobotOut)
async def robot(shell: ShellDep) -> dict[str, Any]:
    """Pose, velocity, mode (running | estopped | fault), who holds each resource, driver."""
    return views.robot(shell.state, shell.control.resources)


@router.post("/estop", response_model=RobotOut, dependencies=Authorized)
async def estop(shell: ShellDep) -> dict[str, Any]:
    """Stop now and stay stopped (tasks keep their place; their deadlines keep running)."""
    await shell.loop.call(EStop())
    return views.robot(shell.state, shell.control.resources)


@router.post("/release", response_model=RobotOut, dependencies=Mutating)
async def release(shell: ShellDep) -> dict[str, Any]:
    """Let the auctions drive the robot again from the next cycle."""
    await shell.loop.call(Release())
    return views.robot(shell.state, shell.control.resources)
