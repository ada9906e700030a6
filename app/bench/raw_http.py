"""A lean HTTP/1.1 load generator for ``abbra bench service`` (``--client raw``).

A general HTTP client (httpx) spends more CPU per request than the service spends serving
it, so on a small machine it caps the rate it is trying to measure. This one keeps only what
a closed-loop submission needs: each connection is a keep-alive asyncio stream; a request is
hand-written bytes (the body is encoded once, before the clock starts); a response is read as
a status line, headers up to the blank line and ``Content-Length`` body bytes. The task id for
the later cancel comes from the ``Location`` header, so the body is never decoded.

:func:`submit_raw` runs the connections in one or more separate processes (``spawn``), so
the load generator does not share the bench's interpreter (nor its GIL) with the stream
readers; each process reports its latencies, statuses and CPU time, and the parent merges
them. ``procs=0`` runs the connections in the calling event loop instead.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit

TASKS_PATH = "/api/v1/tasks"


@dataclass(slots=True)
class Share:
    """What one process does: its bodies (pre-encoded requests) over ``connections``."""

    host: str
    port: int
    token: str | None
    requests: list[bytes]
    connections: int
    keep_active: int
    stop_after_s: float


@dataclass(slots=True)
class Tally:
    """What one process measured; merged by :func:`merge`."""

    latencies_s: list[float] = field(default_factory=list)
    statuses: Counter[int] = field(default_factory=Counter)
    cancels: int = 0
    started: float = 0.0
    ended: float = 0.0
    cpu_s: float = 0.0


def _headers(host: str, port: int, token: str | None) -> bytes:
    lines = [f"Host: {host}:{port}", "Accept: application/json"]
    if token:
        lines.append(f"Authorization: Bearer {token}")
    return ("\r\n".join(lines) + "\r\n").encode()


def post_request(host: str, port: int, token: str | None, body: dict[str, Any]) -> bytes:
    """The bytes of one ``POST /api/v1/tasks`` with a JSON ``body``."""
    payload = json.dumps(body, separators=(",", ":")).encode()
    head = f"POST {TASKS_PATH} HTTP/1.1\r\n".encode() + _headers(host, port, token)
    head += f"Content-Type: application/json\r\nContent-Length: {len(payload)}\r\n\r\n".encode()
    return head + payload


def delete_request(host: str, port: int, token: str | None, task_id: str) -> bytes:
    head = f"DELETE {TASKS_PATH}/{task_id} HTTP/1.1\r\n".encode() + _headers(host, port, token)
    return head + b"Content-Length: 0\r\n\r\n"


async def read_response(reader: asyncio.StreamReader) -> tuple[int, dict[bytes, bytes], bytes]:
    """Status, headers (lower-case names) and body of one response with ``Content-Length``."""
    head = await reader.readuntil(b"\r\n\r\n")
    status_line, _, rest = head.partition(b"\r\n")
    parts = status_line.split(b" ", 2)
    if len(parts) < 2 or not parts[0].startswith(b"HTTP/1."):
        raise ConnectionError(f"not an HTTP/1.x status line: {status_line[:80]!r}")
    status = int(parts[1])
    headers: dict[bytes, bytes] = {}
    for line in rest.split(b"\r\n"):
        name, sep, value = line.partition(b":")
        if sep:
            headers[name.strip().lower()] = value.strip()
    length = int(headers.get(b"content-length", b"0"))
    body = await reader.readexactly(length) if length else b""
    return status, headers, body


async def run_share(share: Share) -> Tally:
    """Send every request of ``share`` over its connections, closed loop; the tally."""
    tally = Tally()
    pending = iter(share.requests)
    created: list[str] = []
    streams = [
        await asyncio.open_connection(share.host, share.port) for _ in range(share.connections)
    ]
    cpu0 = time.process_time()
    tally.started = time.perf_counter()
    stop_at = tally.started + share.stop_after_s

    async def exchange(
        reader: asyncio.StreamReader, writer: asyncio.StreamWriter, request: bytes
    ) -> tuple[int, dict[bytes, bytes]]:
        writer.write(request)
        status, headers, _ = await read_response(reader)
        if headers.get(b"connection", b"").lower() == b"close":
            raise ConnectionError("the server closed the keep-alive connection")
        return status, headers

    async def worker(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        for request in pending:
            t0 = time.perf_counter()
            if t0 > stop_at:
                return
            try:
                status, headers = await exchange(reader, writer, request)
            except (ConnectionError, asyncio.IncompleteReadError, ValueError):
                tally.statuses[0] += 1
                return
            tally.latencies_s.append(time.perf_counter() - t0)
            tally.statuses[status] += 1
            location = headers.get(b"location")
            if status == 201 and location:
                created.append(location.rsplit(b"/", 1)[-1].decode())
            if share.keep_active and len(created) > share.keep_active:
                task_id = created.pop(0)
                cancel = delete_request(share.host, share.port, share.token, task_id)
                try:
                    status, _ = await exchange(reader, writer, cancel)
                except (ConnectionError, asyncio.IncompleteReadError, ValueError):
                    return
                if status == 200:
                    tally.cancels += 1

    try:
        await asyncio.gather(*(worker(r, w) for r, w in streams))
    finally:
        tally.ended = time.perf_counter()
        tally.cpu_s = time.process_time() - cpu0
        for _, writer in streams:
            writer.close()
    return tally


def _child(share: Share, out: Any) -> None:
    """Process entry point: run the share, send the tally back."""
    try:
        out.send(("ok", asyncio.run(run_share(share))))
    except Exception as exc:  # reported to the parent, which raises it
        out.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        out.close()


def merge(tallies: list[Tally], connections: int) -> dict[str, Any]:
    """One summary (the same keys as the httpx path) from every process's tally."""
    statuses: Counter[int] = Counter()
    latencies: list[float] = []
    for t in tallies:
        statuses.update(t.statuses)
        latencies.extend(t.latencies_s)
    latencies.sort()
    wall_s = max(t.ended for t in tallies) - min(t.started for t in tallies) if tallies else 0.0

    def pick(q: float) -> float | None:
        if not latencies:
            return None
        return round(latencies[min(len(latencies) - 1, int(q * len(latencies)))] * 1000.0, 2)

    return {
        "posts": sum(statuses.values()),
        "clients": connections,
        "accepted": statuses[201],
        "statuses": {str(k): v for k, v in sorted(statuses.items())},
        "cancels": sum(t.cancels for t in tallies),
        "wall_s": round(wall_s, 3),
        "per_s": round(statuses[201] / wall_s, 1) if wall_s > 0 else 0.0,
        "latency_ms_p50": pick(0.50),
        "latency_ms_p99": pick(0.99),
        "load_cpu_s": round(sum(t.cpu_s for t in tallies), 3),
    }


def shares(
    url: str,
    token: str | None,
    bodies: list[dict[str, Any]],
    *,
    connections: int,
    procs: int,
    keep_active: int,
    stop_after_s: float,
) -> list[Share]:
    """Split the bodies and connections over ``max(procs, 1)`` shares."""
    parts = urlsplit(url)
    host, port = parts.hostname or "127.0.0.1", parts.port or 80
    n = max(1, min(procs, connections))
    out = []
    for k in range(n):
        mine = bodies[k::n]
        conns = connections // n + (1 if k < connections % n else 0)
        out.append(
            Share(
                host=host,
                port=port,
                token=token,
                requests=[post_request(host, port, token, b) for b in mine],
                connections=max(1, conns),
                keep_active=max(1, keep_active // n) if keep_active else 0,
                stop_after_s=stop_after_s,
            )
        )
    return out


async def submit_raw(
    url: str,
    token: str | None,
    bodies: list[dict[str, Any]],
    *,
    connections: int,
    procs: int,
    keep_active: int,
    stop_after_s: float,
) -> dict[str, Any]:
    """POST every body over ``connections`` keep-alive connections in ``procs`` processes."""
    work = shares(
        url,
        token,
        bodies,
        connections=connections,
        procs=procs,
        keep_active=keep_active,
        stop_after_s=stop_after_s,
    )
    if procs <= 0:
        return merge([await run_share(work[0])], connections)
    ctx = multiprocessing.get_context("spawn")
    pipes, children = [], []
    for share in work:
        mine, theirs = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_child, args=(share, theirs), daemon=True)
        child.start()
        theirs.close()
        pipes.append(mine)
        children.append(child)
    try:
        replies = [await asyncio.to_thread(p.recv) for p in pipes]
    except EOFError as exc:
        raise RuntimeError("a load process ended without reporting") from exc
    finally:
        for child in children:
            child.join(timeout=10)
            if child.is_alive():
                child.kill()
    errors = [detail for kind, detail in replies if kind != "ok"]
    if errors:
        raise RuntimeError(f"load process failed: {errors[0]}")
    return merge([tally for _, tally in replies], connections)
