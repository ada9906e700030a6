"""``/api/v1/robot``: the robot's state, and the emergency stop and its release.

The emergency stop is not rate-limited (it must always get through) and acts at once: the
driver is told to stop in the request, and every cycle writes zero velocity until
``release``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.deps import Authorized, Mutating, RuntimeDep
from app.api.schemas import RobotOut

router = APIRouter(prefix="/robot", tags=["robot"])


@router.get("", response_model=RobotOut)
async def robot(runtime: RuntimeDep) -> dict[str, Any]:
    """Pose, velocity, mode (running | estopped | fault), who holds each resource, driver."""
    return runtime.views.robot()


@router.post("/estop", response_model=RobotOut, dependencies=Authorized)
async def estop(runtime: RuntimeDep) -> dict[str, Any]:
    """Stop now and stay stopped (tasks keep their place; their deadlines keep running)."""
    await runtime.estop()
    return runtime.views.robot()


@router.post("/release", response_model=RobotOut, dependencies=Mutating)
async def release(runtime: RuntimeDep) -> dict[str, Any]:
    """Let the auctions drive the robot again from the next cycle."""
    runtime.release()
    return runtime.views.robot()
