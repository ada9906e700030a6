"""``/api/v1/auctions/latest``, ``/api/v1/map`` and ``/api/v1/time``: read-only views."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query

from app.api.deps import ShellDep
from app.api.schemas import MapOut, TimeOut
from app.runtime import views

router = APIRouter(tags=["world"])


@router.get("/auctions/latest")
async def auctions_latest(
    shell: ShellDep,
    limit: Annotated[int | None, Query(ge=1, description="only the highest bids")] = None,
) -> dict[str, Any]:
    """Per resource: the winner and every bid with its metrics, contributions and level."""
    return views.auctions(shell.state, shell.control.resources, limit)


@router.get("/map", response_model=MapOut)
async def world_map(shell: ShellDep) -> dict[str, Any]:
    """Size, walls and objects (``position`` is null while the robot does not know it)."""
    return views.world_map(shell.state, shell.control.world)


@router.get("/time", response_model=TimeOut)
async def robot_time(shell: ShellDep) -> dict[str, Any]:
    """The robot's clock (seconds and ISO), the real wall clock and the speed factor."""
    return views.time_view(shell.state, shell.control.clock, shell.settings)
