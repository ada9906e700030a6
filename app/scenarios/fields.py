"""Small typed readers for scenario fields; every problem is a :class:`ScenarioError` whose
message starts with the field's path (``tasks[2].deadline_s: must be a positive number``)."""

from __future__ import annotations

import math
from typing import Any


class ScenarioError(ValueError):
    """A scenario file is malformed; the message starts with the field's path."""


def _number(v: Any, where: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ScenarioError(f"{where}: must be a {'positive ' if positive else ''}number")
    if positive and v <= 0:
        raise ScenarioError(f"{where}: must be a positive number")
    if nonneg and v < 0:
        raise ScenarioError(f"{where}: must be a number >= 0")
    return float(v)


def _string(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise ScenarioError(f"{where}: must be a non-empty string")
    return v


def _bool(v: Any, where: str) -> bool:
    if not isinstance(v, bool):
        raise ScenarioError(f"{where}: must be true or false")
    return v


def _choice(v: Any, where: str, options: tuple[str, ...]) -> str:
    if v not in options:
        raise ScenarioError(f"{where}: must be one of {', '.join(map(repr, options))}, got {v!r}")
    return str(v)


def _numbers(v: Any, where: str, n: int) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise ScenarioError(f"{where}: must be a list of {n} numbers")
    return tuple(_number(x, f"{where}[{i}]") for i, x in enumerate(v))


def _table(v: Any, where: str) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ScenarioError(f"{where}: must be a table")
    return v


def _unknown(d: dict[str, Any], allowed: set[str], where: str, warnings: list[str]) -> None:
    for k in d:
        if k not in allowed:
            warnings.append(f"{where}{k}: unknown field, ignored")
