"""Dependencies of the routes: the shell, bearer-token auth (``ABBRA_API_TOKEN``), the rate
limit. ``Mutating`` (both) guards every change; ``Authorized`` is the token alone, for the
e-stop, which is never rate-limited."""

from __future__ import annotations

import hmac
import time
from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from starlette.requests import HTTPConnection

from app.api.shell import Shell


async def get_shell(request: Request) -> Shell:
    return request.app.state.shell


ShellDep = Annotated[Shell, Depends(get_shell)]


def authorized(conn: HTTPConnection, query_token: str | None = None) -> bool:
    """Whether ``conn`` carries the bearer token (always true without one); ``query_token``:
    the stream's ``?token=``, read when there is no bearer header."""
    expected: str | None = conn.app.state.settings.token
    if expected is None:
        return True
    scheme, _, value = conn.headers.get("authorization", "").partition(" ")
    supplied = value.strip() if scheme.lower() == "bearer" else query_token
    return supplied is not None and hmac.compare_digest(supplied.encode(), expected.encode())


async def require_token(request: Request) -> None:
    if not authorized(request):
        detail = "authorization: this request needs 'Authorization: Bearer <ABBRA_API_TOKEN>'"
        raise HTTPException(401, detail, headers={"WWW-Authenticate": "Bearer"})


@dataclass(slots=True)
class RateLimiter:
    """A token bucket per client address: ``rate_per_s`` refill, ``burst`` capacity."""

    rate_per_s: float
    burst: float
    _buckets: dict[str, tuple[float, float]] = field(default_factory=dict)

    def take(self, client: str) -> float:
        """0.0 when allowed, else the seconds until a request would be."""
        now = time.monotonic()
        tokens, last = self._buckets.get(client, (self.burst, now))
        tokens = min(self.burst, tokens + (now - last) * self.rate_per_s)
        if tokens >= 1.0:
            self._buckets[client] = (tokens - 1.0, now)
            return 0.0
        self._buckets[client] = (tokens, now)
        if len(self._buckets) > 10_000:  # forget idle clients
            self._buckets = {k: v for k, v in self._buckets.items() if now - v[1] < 60.0}
        return (1.0 - tokens) / self.rate_per_s


async def token_and_rate(request: Request) -> None:
    """The token, then the client's rate: one dependency (FastAPI solves each one apart)."""
    await require_token(request)
    limiter: RateLimiter = request.app.state.rate_limiter
    client = request.client.host if request.client is not None else "unknown"
    wait_s = limiter.take(client)
    if wait_s > 0.0:
        request.app.state.web_metrics.rejected.labels("rate_limit").inc()
        rate = f"rate: more than {limiter.rate_per_s:g} requests/s from {client}"
        retry = {"Retry-After": str(max(1, round(wait_s + 0.5)))}
        raise HTTPException(429, f"{rate}; retry in {wait_s:.3f} s", headers=retry)


Authorized = [Depends(require_token)]
Mutating = [Depends(token_and_rate)]
