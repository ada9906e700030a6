"""``/healthz`` and ``/metrics`` (Prometheus text format, this app's own registry)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from app.api.deps import RuntimeDep

router = APIRouter(tags=["system"])


@router.get("/healthz")
async def healthz(runtime: RuntimeDep) -> Any:
    """200 while the loop runs and cycles; 503 when it stopped or stalled."""
    age_s = runtime.monotonic() - runtime.last_cycle_mono
    stalled = runtime.watchdog_tripped or (runtime.running and age_s > 5.0)
    ok = runtime.started and not stalled
    body = {
        "status": "ok" if ok else "unhealthy",
        "loop": runtime.running,
        "cycles": runtime.cycles,
        "last_cycle_age_s": round(age_s, 4),
        "mode": runtime.mode,
        "fault": runtime.fault,
        "driver": runtime.driver.name,
        "active_tasks": runtime.tasks.active_count,
        "store_errors": len(runtime.store.errors),
    }
    return JSONResponse(body, status_code=200 if ok else 503)


@router.get("/metrics", response_class=Response)
async def metrics(runtime: RuntimeDep) -> Response:
    return Response(generate_latest(runtime.metrics.registry), media_type=CONTENT_TYPE_LATEST)
