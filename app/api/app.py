"""Assemble the FastAPI app: routers, error handlers, limits, the dashboard, the lifespan."""

from __future__ import annotations

import asyncio
import collections
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request, Response
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles
from starlette.routing import Match

from app import __version__
from app.api.deps import RateLimiter
from app.api.errors import install_handlers
from app.api.gate import Gate
from app.api.routes import robot, stream, system, world
from app.api.routes.tasks import task_router
from app.api.schemas import ERRORS
from app.api.shell import LoopHandle, LoopParts, Shell, WebMetrics
from app.recording.winners import WinnerLog
from app.runtime.control import ControlLoop
from app.runtime.hub import Hub, StreamFeed
from app.runtime.process import LoopProcess
from app.settings import Settings, get_settings

PLACEHOLDER = """<!doctype html><html><head><meta charset="utf-8"><title>ABBRA</title></head>
<body><h1>ABBRA is running</h1><p>The dashboard files (<code>web/</code>) are not installed.
The API is at <a href="/docs">/docs</a>; the live stream at <code>/api/v1/stream</code>.</p>
</body></html>"""


def create_app(
    settings: Settings | None = None,
    *,
    loop: ControlLoop | LoopProcess | None = None,
    run_loop: bool = True,
) -> FastAPI:
    """The ABBRA service app for ``settings`` (default: from the environment). Its lifespan
    owns every background part: it starts the control loop (``loop``, else one built from
    ``settings``; where it runs: docs/loop-process.md) and hangs the stream feed on it; on the
    way out it closes the streams and stops the loop, which leaves zero velocity as the
    driver's last command. ``run_loop=False``: nobody paces it (tests call ``loop.step()``)."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from app.runtime.factory import Served

        web: WebMetrics = app.state.web_metrics
        hub = Hub(settings.stream_queue, on_drop=web.stream_dropped.inc)
        handle: LoopHandle
        parts: LoopParts
        own_process = loop is None and run_loop and settings.loop_host == "process"
        if isinstance(loop, LoopProcess) or (own_process and settings.db != ":memory:"):
            child = loop if isinstance(loop, LoopProcess) else LoopProcess(settings)
            await asyncio.to_thread(child.start)  # the loop in a process of its own
            await child.attach()  # its states and answers read on this event loop
            handle = parts = child
            app.state.winners = WinnerLog(child.store)
        else:  # on a thread of this process, or stepped by the caller
            served = Served(settings, loop)
            control = parts = served.control
            handle = served.thread if run_loop else control
            app.state.recording = served.recording
            app.state.winners = served.recording.winners
            await (asyncio.to_thread(served.thread.start) if run_loop else control.start())
        feed = StreamFeed(
            hub,
            asyncio.get_running_loop(),
            resources=parts.resources,
            settings=settings,
            summary=parts.summary,
        )
        parts.add_listener(feed)
        shell = Shell(handle, parts, hub, settings, web)
        app.state.shell = app.state.tasks = app.state.stream = shell
        app.state.world = parts.world
        try:
            yield
        finally:
            for task in list(app.state.stream_tasks):
                task.cancel()
            parts.remove_listener(feed)
            if isinstance(handle, LoopProcess):
                await handle.close()
            else:
                if not run_loop:
                    await control.shutdown()
                await asyncio.to_thread(served.stop)

    app = new_app(
        settings,
        lifespan,
        title="ABBRA",
        version=__version__,
        summary="Auction behavior-based task arbitration for a service robot",
    )
    for router in (task_router(), robot.router, world.router, world.image, stream.router):
        app.include_router(router, prefix="/api/v1", responses=ERRORS)  # one level: less matching
    app.include_router(system.router)
    return finish(app, settings)


def new_app(settings: Settings, lifespan: Any, **meta: Any) -> FastAPI:
    """An app with what every ABBRA server has (the robot's and the fleet's): the error
    handlers, the request gate (body limit included), the rate limiter, stream bookkeeping."""
    app = FastAPI(lifespan=lifespan, **meta)
    app.state.settings = settings
    app.state.stream_tasks = set()
    app.state.streams_per_client = collections.Counter()
    app.state.rate_limiter = RateLimiter(settings.rate_limit_per_s, settings.burst)
    app.state.web_metrics = WebMetrics()
    install_handlers(app)
    app.add_middleware(Gate, settings=settings)
    return app


def finish(app: FastAPI, settings: Settings) -> FastAPI:
    """The answers for unknown ``/api`` paths (404, 405 with ``Allow``, a redirect without
    the trailing slash) and the dashboard at ``/`` (``settings.web_dir``, else the source
    tree's ``web/`` or ``./web``; a placeholder page without one); add them after every route."""
    routes = list(app.router.routes)  # the served ones: not the catch-all, nor the dashboard

    @app.api_route(
        "/api/{rest:path}",
        methods=["GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"],
        include_in_schema=False,
    )
    async def no_such_endpoint(rest: str, request: Request) -> Response:
        if rest.endswith("/") and rest.strip("/"):
            url = request.url.replace(path="/api/" + rest.rstrip("/"))
            return RedirectResponse(str(url), status_code=307)
        allowed = [
            method
            for method in ("GET", "POST", "PUT", "PATCH", "DELETE")
            if any(r.matches({**request.scope, "method": method})[0] is Match.FULL for r in routes)
        ]
        if allowed:
            detail = f"method: {request.method} is not served here; use {', '.join(allowed)}"
            return JSONResponse({"detail": detail}, 405, headers={"Allow": ", ".join(allowed)})
        return JSONResponse({"detail": f"path: no endpoint /api/{rest} (see /docs)"}, 404)

    here = [Path(__file__).resolve().parents[2] / "web", Path.cwd() / "web"]
    folders = [Path(settings.web_dir)] if settings.web_dir else here
    web = next((f for f in folders if (f / "index.html").is_file()), None)
    if web is None:

        @app.get("/", response_class=HTMLResponse, include_in_schema=False)
        async def placeholder() -> str:
            return PLACEHOLDER
    else:
        app.mount("/static", StaticFiles(directory=web), name="static")
        app.mount("/", StaticFiles(directory=web, html=True), name="web")
    return app
