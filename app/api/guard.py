"""Keep request handling out of the control loop's way (ASGI middleware).

HTTP handlers and the control loop share one event loop, and asyncio cannot preempt a
callback: when the loop's timer falls due while a burst of requests is being handled, the
wake-up waits for the whole burst (with eight busy connections, several milliseconds). So a
request that arrives in the *quiet window* just before the loop's next wake-up waits until
that cycle has run, and only requests already under way share the window with the wake-up.

The window is ``request_quiet_s`` plus :data:`PER_REQUEST_S` for every request already under
way (each may still have a piece of work to run when its store commit lands), and at most a
quarter of a tick. Requests are delayed by at most the window plus one cycle, never refused;
while the loop is not running on its own (tests stepping cycles by hand) nothing waits.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Receive, Scope, Send

from app.runtime.loop import Runtime

PER_REQUEST_S = 0.0003
"""Window added per request under way: about what its last piece of work costs."""


class LoopGuard:
    """ASGI middleware: HTTP requests start outside the loop's quiet window."""

    def __init__(self, app: ASGIApp, quiet_s: float) -> None:
        self.app = app
        self.quiet_s = quiet_s
        self.under_way = 0
        """Requests past the guard and not yet answered."""

    def window_s(self, runtime: Runtime) -> float:
        """The quiet window before the next wake-up, for the requests now under way."""
        return min(self.quiet_s + PER_REQUEST_S * self.under_way, 0.25 * runtime.tick_s)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        runtime: Runtime | None = getattr(scope["app"].state, "runtime", None)
        if runtime is not None and runtime.next_wake_mono is not None:
            await runtime.clear_of_the_loop(self.window_s(runtime))
        self.under_way += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.under_way -= 1
