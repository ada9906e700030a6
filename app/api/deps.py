"""Dependencies of the routes: the shell (:mod:`app.api.shell`), bearer-token auth, the
rate limit.

The ``Mutating`` dependency list guards every request that changes something: with
``ABBRA_API_TOKEN`` set it needs ``Authorization: Bearer <token>`` (401 otherwise), and each
client gets a token bucket of requests per second (429 with ``Retry-After`` past it).
"""

from __future__ import annotations

import hmac
import time
from collections.abc import Callable
from typing import Annotated

from fastapi import Depends, HTTPException, Request, WebSocket

from app.api.shell import Shell
from app.settings import Settings


async def get_shell(request: Request) -> Shell:
    shell: Shell = request.app.state.shell
    return shell


ShellDep = Annotated[Shell, Depends(get_shell)]


def token_ok(
    expected: str | None, authorization: str | None, query_token: str | None = None
) -> bool:
    """Whether the request carries the expected bearer token (always true without one)."""
    if expected is None:
        return True
    scheme, _, value = (authorization or "").partition(" ")
    supplied = value.strip() if scheme.lower() == "bearer" else query_token
    return supplied is not None and hmac.compare_digest(supplied.encode(), expected.encode())


async def require_token(request: Request) -> None:
    settings: Settings = request.app.state.settings
    if not token_ok(settings.token, request.headers.get("authorization")):
        raise HTTPException(
            status_code=401,
            detail="authorization: this request needs 'Authorization: Bearer <ABBRA_API_TOKEN>'",
            headers={"WWW-Authenticate": "Bearer"},
        )


def websocket_token_ok(websocket: WebSocket) -> bool:
    settings: Settings = websocket.app.state.settings
    headers, query = websocket.headers, websocket.query_params
    return token_ok(settings.token, headers.get("authorization"), query.get("token"))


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


async def rate_limit(request: Request) -> None:
    limiter: RateLimiter = request.app.state.rate_limiter
    client = request.client.host if request.client is not None else "unknown"
    wait_s = limiter.take(client)
    if wait_s <= 0.0:
        return
    request.app.state.web_metrics.rejected.labels("rate_limit").inc()
    raise HTTPException(
        status_code=429,
        detail=f"rate: more than {limiter.rate_per_s:g} requests/s from {client}; "
        f"retry in {wait_s:.3f} s",
        headers={"Retry-After": f"{max(1, round(wait_s + 0.5))}"},
    )


Authorized = [Depends(require_token)]
Mutating = [Depends(require_token), Depends(rate_limit)]
