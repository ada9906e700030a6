"""Compact JSON for the service's hot paths (responses, stream frames, store rows).

``orjson`` encodes the same JSON as ``json.dumps(..., separators=(",", ":"))`` several times
faster, and the service encodes a record or a message per request, per stream frame and per
stored event, on the one core it shares with the control loop. Non-finite floats (never
expected) become ``null`` rather than invalid JSON; numpy scalars and arrays are encoded as
numbers and lists; non-string keys are written as strings.

Hashes that are persisted (the ``Idempotency-Key`` request digest) keep the standard
library's encoding, so they stay stable whatever this module uses.
"""

from __future__ import annotations

from typing import Any

import orjson

_OPTIONS = orjson.OPT_NON_STR_KEYS | orjson.OPT_SERIALIZE_NUMPY


def dumps(value: Any) -> bytes:
    """``value`` as compact UTF-8 JSON."""
    return orjson.dumps(value, option=_OPTIONS)


def dumps_text(value: Any) -> str:
    """``value`` as compact JSON text."""
    return orjson.dumps(value, option=_OPTIONS).decode()
