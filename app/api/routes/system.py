"""``/healthz`` and ``/metrics`` (Prometheus text format, this app's own registry)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from app.api.deps import ShellDep

router = APIRouter(tags=["system"])


@router.get("/healthz")
async def healthz(shell: ShellDep) -> Any:
    """200 while the loop runs and cycles; 503 when it stopped or stalled."""
    state = shell.state
    control = shell.control
    age_s = control.monotonic() - state.mono
    tripped = (state.fault or "").startswith("watchdog")
    stalled = tripped or (state.running and age_s > 5.0)
    ok = control.started and not stalled
    body = {
        "status": "ok" if ok else "unhealthy",
        "loop": state.running,
        "cycles": state.cycle,
        "last_cycle_age_s": round(age_s, 4),
        "mode": state.mode,
        "fault": state.fault,
        "driver": control.driver.name,
        "active_tasks": len(state.tasks),
        "store_errors": len(control.store.errors),
    }
    return JSONResponse(body, status_code=200 if ok else 503)


@router.get("/metrics", response_class=Response)
async def metrics(shell: ShellDep) -> Response:
    registry = shell.control.metrics.registry
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
