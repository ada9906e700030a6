"""A round's input as plain JSON: what ``/arbiter/input`` records and ``abbra replay`` reads.

:func:`round_to_json` writes an :class:`~app.arbiter.RoundInput` as finite floats, strings,
lists, dicts and ``None`` (the ``input`` of :data:`~app.recording.schemas.ARBITER_INPUT_SCHEMA`);
:func:`round_from_json` reads it back, and :func:`~app.arbiter.redecide` then gives the live
round's levels to the bit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from app.arbiter import Bid, Metric, RoundInput
from app.arbiter.bid_table import table_of_bids


def round_to_json(round_input: RoundInput) -> dict[str, Any]:
    """Plain JSON values of everything the round read (NaN columns left out)."""
    a = round_input.arrays
    cols = [(c, a.kind(c), v.tolist()) for c, v in a.values.items()]
    dl, tl, st = a.deadline.tolist(), a.time_left.tolist(), a.start.tolist()
    bids = [
        {
            "behavior": name,
            "task": task,
            "metrics": [
                {"kind": k, "value": v[i], "better": a.better(c, i)}
                for c, k, v in cols
                if v[i] == v[i]
            ],
            "deadline": None if dl[i] != dl[i] else dl[i],
            "time_left": tl[i],
            "start": None if st[i] != st[i] else st[i],
        }
        for i, (name, task) in enumerate(zip(a.behaviors, round_input.tasks, strict=True))
    ]
    return {
        "now": round_input.now,
        "resource": round_input.resource,
        "incumbent": round_input.incumbent,
        "rule": round_input.rule,
        "params": plain(round_input.params),
        "columns": [[c, k] for c, k, _ in cols],
        "bids": bids,
    }


def round_from_json(data: Mapping[str, Any]) -> RoundInput:
    """The input :func:`round_to_json` wrote (``ValueError`` naming a malformed bid)."""
    raw = data["bids"]
    bids = [
        Bid(
            b["behavior"],
            [Metric(m["kind"], m["value"], m["better"]) for m in b["metrics"]],
            b["deadline"],
            b["time_left"],
            b["start"],
        )
        for b in raw
    ]
    arrays = table_of_bids(bids).arrays
    # The recorded column order gives the same sums; a column no bid carried is not rebuilt.
    order = [c for c, _ in data.get("columns", []) if c in arrays.values]
    if set(order) == set(arrays.values):
        arrays = dataclasses.replace(arrays, values={c: arrays.values[c] for c in order})
    return RoundInput(
        float(data["now"]),
        str(data["resource"]),
        data.get("incumbent"),
        str(data["rule"]),
        dict(data.get("params") or {}),
        arrays,
        [b.get("task") for b in raw],
    )


def plain(value: Any) -> Any:
    """``value`` with numpy arrays, tuples and numbers turned into plain JSON values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
