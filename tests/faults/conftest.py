"""Real ``abbra serve`` processes for the fault suite (issue 16), on free loopback ports.

Every server a test starts is killed when it ends; every wait is bounded. The helpers here
speak raw sockets where httpx would tidy the request up (half-sent requests, duplicate
headers, lone surrogates) and read the server's own figures from ``/metrics``.
"""

from __future__ import annotations

import re
import socket
from pathlib import Path
from typing import Any

import httpx

from tests.service.test_server import Server, free_port, servers, start

__all__ = ["Server", "free_port", "metric", "raw_request", "servers", "start"]


def metric(server: Server, name: str, labels: str = "") -> float:
    """One sample of ``/metrics`` (``labels`` as written there, e.g. ``le="0.002"``)."""
    text = httpx.get(f"{server.url}/metrics", timeout=10).text
    pattern = re.escape(name) + (r"\{" + re.escape(labels) + r"\}" if labels else "") + r" (\S+)"
    found = re.search(r"^" + pattern + r"$", text, re.M)
    assert found is not None, f"{name}{{{labels}}} not in /metrics"
    return float(found.group(1))


def raw_request(server: Server, data: bytes, timeout_s: float = 10.0) -> bytes:
    """Send ``data`` as it is and read the answer until the server closes or goes quiet."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=timeout_s) as sock:
        sock.sendall(data)
        chunks: list[bytes] = []
        try:
            while chunk := sock.recv(65536):
                chunks.append(chunk)
                if b"\r\n\r\n" in b"".join(chunks) and _complete(b"".join(chunks)):
                    break
        except TimeoutError:
            pass
    return b"".join(chunks)


def _complete(answer: bytes) -> bool:
    head, _, body = answer.partition(b"\r\n\r\n")
    length = re.search(rb"(?i)content-length: *(\d+)", head)
    return length is not None and len(body) >= int(length.group(1))


def status_of(answer: bytes) -> int:
    return int(answer.split(b" ", 2)[1])


def db_in(tmp_path: Path, name: str = "abbra.db") -> Path:
    return tmp_path / name


def post(server: Server, body: Any, **kw: Any) -> httpx.Response:
    return httpx.post(f"{server.url}/api/v1/tasks", json=body, timeout=30, **kw)
