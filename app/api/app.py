"""Assemble the FastAPI app: routers, error handlers, limits, the dashboard, the lifespan.

``create_app(settings)`` only wires things together. The lifespan owns every background
task: it builds and starts the :class:`~app.runtime.loop.Runtime` (driver, store, restored
tasks), runs the control loop and its watchdog, and on the way out cancels them, closes the
streams and leaves zero velocity as the driver's last command.

Tests pass a ready runtime and ``run_loop=False`` and drive cycles themselves.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import APIRouter, FastAPI, Request, Response
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles
from starlette.types import ASGIApp, Receive, Scope, Send

from app import __version__
from app.api.deps import RateLimiter
from app.api.errors import BodyLimit, install_handlers
from app.api.guard import LoopGuard
from app.api.hot import HotTasks
from app.api.routes import robot, stream, system, tasks, world
from app.runtime.feeder import feed
from app.runtime.loop import Runtime
from app.settings import Settings, get_settings

log = logging.getLogger("abbra.api")

PLACEHOLDER = """<!doctype html><html><head><meta charset="utf-8"><title>ABBRA</title></head>
<body><h1>ABBRA is running</h1><p>The dashboard files (<code>web/</code>) are not installed.
The API is at <a href="/docs">/docs</a>; the live stream at <code>/api/v1/stream</code>.</p>
</body></html>"""


def find_web_dir(settings: Settings) -> Path | None:
    """The dashboard folder: ``settings.web_dir`` if given, else the source tree's ``web/``
    or ``./web``; ``None`` when there is no ``index.html``."""
    if settings.web_dir:
        candidates = [Path(settings.web_dir)]
    else:
        candidates = [Path(__file__).resolve().parents[2] / "web", Path.cwd() / "web"]
    for folder in candidates:
        if (folder / "index.html").is_file():
            return folder
    return None


def create_app(
    settings: Settings | None = None,
    *,
    runtime: Runtime | None = None,
    run_loop: bool = True,
    args: argparse.Namespace | None = None,
    hot_routes: bool = True,
) -> FastAPI:
    """The ABBRA service app for ``settings`` (default: from the environment).

    ``hot_routes=False`` serves task creation and cancellation through the FastAPI routes
    instead of :class:`~app.api.hot.HotTasks` (tests compare the two).
    """
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from app.runtime.factory import build_runtime

        rt = runtime or build_runtime(settings, args=args)
        app.state.runtime = rt
        await rt.start()
        background: list[asyncio.Task[None]] = []
        if run_loop:
            gc.collect()
            gc.freeze()  # start-up objects (map, library, world) leave the collector's work
            background = [
                asyncio.create_task(rt.run(), name="abbra-loop"),
                asyncio.create_task(rt.watchdog(), name="abbra-watchdog"),
            ]
        if rt.schedule is not None:
            feeder = feed(rt, rt.schedule, rt.scenario_name)
            background.append(asyncio.create_task(feeder, name="abbra-scenario"))
        for task in background:
            task.add_done_callback(_report_crash)
        try:
            yield
        finally:
            for task in list(app.state.stream_tasks):
                task.cancel()
            for task in background:
                task.cancel()
            for task in background:
                with contextlib.suppress(BaseException):
                    await task
            await rt.shutdown()

    app = ServiceApp(
        title="ABBRA",
        version=__version__,
        summary="Auction behavior-based task arbitration for a service robot",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.runtime = runtime
    app.state.stream_tasks = set()
    app.state.rate_limiter = RateLimiter(settings.rate_limit_per_s, settings.rate_burst)
    install_handlers(app)
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    inner: ASGIApp = app.framework
    if hot_routes:  # in front of the framework: it checks the size of what it reads itself
        inner = HotTasks(inner, max_bytes=settings.max_body_bytes)
    app.front = LoopGuard(inner, quiet_s=settings.request_quiet_s)

    api = APIRouter(prefix="/api/v1")
    for module in (tasks, robot, world, stream):
        api.include_router(module.router)
    app.include_router(api)
    app.include_router(system.router)

    @app.api_route(
        "/api/{rest:path}", methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
        include_in_schema=False,
    )  # fmt: skip
    async def no_such_endpoint(rest: str, request: Request) -> Response:
        if rest.endswith("/") and rest.strip("/"):
            url = request.url.replace(path="/api/" + rest.rstrip("/"))
            return RedirectResponse(str(url), status_code=307)
        return JSONResponse({"detail": f"path: no endpoint /api/{rest} (see /docs)"}, 404)

    web = find_web_dir(settings)
    if web is None:

        @app.get("/", response_class=HTMLResponse, include_in_schema=False)
        async def placeholder() -> str:
            return PLACEHOLDER
    else:
        app.mount("/static", StaticFiles(directory=web), name="static")
        app.mount("/", StaticFiles(directory=web, html=True), name="web")
    return app


class ServiceApp(FastAPI):
    """The FastAPI app with a lean front for HTTP requests.

    Every HTTP request passes :class:`~app.api.guard.LoopGuard` first (so it starts outside
    the control loop's quiet window), then :class:`~app.api.hot.HotTasks`, which answers
    task creation and cancellation itself; everything else (and anything the hot routes hand
    back) goes through the framework's own stack (:meth:`framework`). WebSocket and
    lifespan messages go straight to the framework.
    """

    front: ASGIApp | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if self.front is not None and scope["type"] == "http":
            scope["app"] = self
            await self.front(scope, receive, send)
        else:
            await super().__call__(scope, receive, send)

    async def framework(self, scope: Scope, receive: Receive, send: Send) -> None:
        """The FastAPI application proper: its middleware, routes and error handlers."""
        await super().__call__(scope, receive, send)


def _report_crash(task: asyncio.Task[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("background task %s died", task.get_name(), exc_info=task.exception())
