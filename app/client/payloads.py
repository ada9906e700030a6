"""Building request bodies for the service, checked before they leave the machine.

The service validates everything again (and is the authority: it knows the map and the
objects), but catching the obvious mistakes here gives scripts and the CLI a clear message
naming the field without a round trip: a ``goto`` without a target, a non-finite coordinate,
two kinds of deadline at once, an unparseable ``deadline_at``. Every check raises
``ValueError("field: problem")``, the same convention the service uses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

#: The five task kinds (see ``app.tasks.TaskKind``); kept here so the client has no server deps.
KINDS = ("goto", "visit", "find", "pick", "drop")
NEEDS_TARGET = frozenset({"goto", "drop"})
NEEDS_OBJECT = frozenset({"visit", "find", "pick"})
CONSTRAINTS = ("critical", "preferred")
STATUSES = ("queued", "active", "completed", "missed", "cancelled", "failed")
FINAL = frozenset({"completed", "missed", "cancelled", "failed"})
"""Statuses a task never leaves."""


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name}: must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name}: must be a finite number, got {value!r}")
    return number


def parse_instant(name: str, text: str | datetime) -> datetime:
    """An ISO 8601 instant; a time without a zone is taken as UTC (the service's clock)."""
    if isinstance(text, datetime):
        moment = text
    else:
        try:
            moment = datetime.fromisoformat(text.strip())
        except ValueError:
            raise ValueError(
                f"{name}: not an ISO 8601 time: {text!r} (e.g. 2026-01-01T12:00:00Z)"
            ) from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return moment


def task_body(
    kind: str,
    *,
    target: tuple[float, float] | Mapping[str, float] | None = None,
    object: str | None = None,
    deadline_s: float | None = None,
    deadline_at: str | datetime | None = None,
    constraint: str | None = None,
    label: str | None = None,
    requester: str | None = None,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON body of ``POST /api/v1/tasks``; raises ``ValueError`` naming the bad field."""
    if kind not in KINDS:
        raise ValueError(f"kind: must be one of {', '.join(KINDS)}, got {kind!r}")
    body: dict[str, Any] = {"kind": kind}
    if target is not None:
        if isinstance(target, Mapping):
            if set(target) != {"x", "y"}:
                raise ValueError(f"target: needs exactly x and y, got {sorted(target)}")
            x, y = target["x"], target["y"]
        else:
            if len(target) != 2:
                raise ValueError(f"target: needs (x, y), got {target!r}")
            x, y = target
        body["target"] = {"x": _finite("target.x", x), "y": _finite("target.y", y)}
    elif kind in NEEDS_TARGET:
        raise ValueError(f"target: kind {kind!r} needs a target (x, y)")
    if object is not None:
        if not isinstance(object, str) or not object.strip():
            raise ValueError(f"object: must be a non-empty name, got {object!r}")
        body["object"] = object.strip()
    elif kind in NEEDS_OBJECT:
        raise ValueError(f"object: kind {kind!r} needs an object name")
    if deadline_s is not None and deadline_at is not None:
        raise ValueError("deadline_s: give deadline_s or deadline_at, not both")
    if deadline_s is not None:
        seconds = _finite("deadline_s", deadline_s)
        if seconds <= 0:
            raise ValueError(f"deadline_s: must be positive (seconds from now), got {seconds:g}")
        body["deadline_s"] = seconds
    if deadline_at is not None:
        body["deadline_at"] = parse_instant("deadline_at", deadline_at).isoformat()
    if constraint is not None:
        if constraint not in CONSTRAINTS:
            raise ValueError(f"constraint: must be critical or preferred, got {constraint!r}")
        if "deadline_s" not in body and "deadline_at" not in body:
            raise ValueError(f"constraint: {constraint!r} needs a deadline_s or deadline_at")
        body["constraint"] = constraint
    if label is not None:
        if not label.strip():
            raise ValueError("label: must not be empty")
        body["label"] = label
    if requester is not None:
        if not requester.strip():
            raise ValueError("requester: must not be empty")
        body["requester"] = requester
    for key, value in (extra or {}).items():
        if key in body:
            raise ValueError(f"{key}: given twice")
        body[key] = value
    return body


def check_status(status: str | None) -> str | None:
    """A task status filter (one status or a comma-separated list), or None for all."""
    if status is None:
        return None
    for part in status.split(","):
        if part.strip() not in STATUSES:
            raise ValueError(f"status: must be one of {', '.join(STATUSES)}, got {part!r}")
    return status
