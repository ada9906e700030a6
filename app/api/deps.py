"""Dependencies of the routes: the runtime, the settings, bearer-token auth, the rate limit.

``Annotated`` aliases (``RuntimeDep``, ``SettingsDep``) keep the route signatures short; the
``Mutating`` dependency list guards every request that changes something: with
``ABBRA_API_TOKEN`` set it needs ``Authorization: Bearer <token>`` (401 otherwise), and each
client gets a token bucket of requests per second (429 with ``Retry-After`` past it).
"""

from __future__ import annotations

import hmac
import time
from collections.abc import Callable
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request, WebSocket

from app.runtime.loop import Runtime
from app.settings import Settings


async def get_runtime(request: Request) -> Runtime:
    runtime: Runtime = request.app.state.runtime
    return runtime


async def get_settings_dep(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
SettingsDep = Annotated[Settings, Depends(get_settings_dep)]


def token_ok(
    expected: str | None, authorization: str | None, query_token: str | None = None
) -> bool:
    """Whether the request carries the expected bearer token (always true without one)."""
    if expected is None:
        return True
    supplied = None
    if authorization:
        scheme, _, value = authorization.partition(" ")
        if scheme.lower() == "bearer":
            supplied = value.strip()
    if supplied is None:
        supplied = query_token
    if supplied is None:
        return False
    return hmac.compare_digest(supplied.encode(), expected.encode())


def auth_refusal(settings: Settings, authorization: str | None) -> HTTPException | None:
    """The 401 for a mutating request without the expected bearer token, else ``None``."""
    if token_ok(settings.token, authorization):
        return None
    return HTTPException(
        status_code=401,
        detail="authorization: this request needs 'Authorization: Bearer <ABBRA_API_TOKEN>'",
        headers={"WWW-Authenticate": "Bearer"},
    )


async def require_token(request: Request) -> None:
    refusal = auth_refusal(request.app.state.settings, request.headers.get("authorization"))
    if refusal is not None:
        raise refusal


def websocket_token_ok(websocket: WebSocket) -> bool:
    settings: Settings = websocket.app.state.settings
    return token_ok(
        settings.token,
        websocket.headers.get("authorization"),
        websocket.query_params.get("token"),
    )


class RateLimiter:
    """A token bucket per client address: ``rate_per_s`` refill, ``burst`` capacity."""

    def __init__(
        self, rate_per_s: float, burst: int, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.rate_per_s = rate_per_s
        self.burst = float(burst)
        self._clock = clock
        self._buckets: dict[str, tuple[float, float]] = {}

    def take(self, client: str) -> float:
        """0.0 when allowed, else the seconds until a request would be."""
        now = self._clock()
        tokens, last = self._buckets.get(client, (self.burst, now))
        tokens = min(self.burst, tokens + (now - last) * self.rate_per_s)
        if tokens >= 1.0:
            self._buckets[client] = (tokens - 1.0, now)
            return 0.0
        self._buckets[client] = (tokens, now)
        if len(self._buckets) > 10_000:  # forget idle clients
            self._buckets = {k: v for k, v in self._buckets.items() if now - v[1] < 60.0}
        return (1.0 - tokens) / self.rate_per_s


def rate_refusal(state: Any, client: str) -> HTTPException | None:
    """Take a token from ``client``'s bucket (``state``: the app's state); the 429 when
    the bucket is empty, else ``None``."""
    limiter: RateLimiter = state.rate_limiter
    wait_s = limiter.take(client)
    if wait_s <= 0.0:
        return None
    runtime: Runtime = state.runtime
    runtime.metrics.rejected.labels("rate_limit").inc()
    return HTTPException(
        status_code=429,
        detail=f"rate: more than {limiter.rate_per_s:g} requests/s from {client}; "
        f"retry in {wait_s:.3f} s",
        headers={"Retry-After": f"{max(1, round(wait_s + 0.5))}"},
    )


async def rate_limit(request: Request) -> None:
    if getattr(request.state, "abbra_limited", False):
        return  # the hot route (app.api.hot) already took this request's token
    client = request.client.host if request.client is not None else "unknown"
    refusal = rate_refusal(request.app.state, client)
    if refusal is not None:
        raise refusal


Authorized = [Depends(require_token)]
Mutating = [Depends(require_token), Depends(rate_limit)]
