"""How a round is decided: a bid table, the mutex's rule, the column auction. One path.

Every round of every mutex goes the same way::

    params = rule.prepare(arrays, now)          # what the rule reads besides the bids
    round_input = RoundInput(now, resource, incumbent, rule.name, params, arrays, tasks)
    outcome = redecide(round_input)             # pure: levels, contributions, winner
    rule.commit(outcome.state)                  # a rule that keeps state (a plan) moves on

:func:`redecide` is a pure function of the :class:`RoundInput`, so a recorded round (its
:meth:`RoundInput.to_dict`, plain JSON values) gives the identical winner when decided
again: the recorder writes inputs as ``/arbiter/input`` and ``abbra replay`` calls it.

A rule is a name and a pure level function in :data:`RULES`: ``"paper"`` is eqs. 5-7
(:func:`~app.arbiter.column_auction.auction_levels`), ``"plus"`` is ABBRA-plus
(:func:`app.arbiter.plus.plus_round`). The live rule object only prepares the round's
parameters (travel times, its plan) and keeps state between rounds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from app.arbiter.auction import AuctionResult, Bid, Metric
from app.arbiter.bid_table import BidTable, table_of_bids
from app.arbiter.column_auction import BidArrays, FloatArray, auction_levels, pick_index
from app.arbiter.plus_rule import plus_round

#: ``(arrays, now, params) -> (levels, contributions per column, state after the round)``.
LevelFunction = Callable[
    [BidArrays, float, Mapping[str, Any]], tuple[FloatArray, dict[str, FloatArray], Any]
]


def paper_round(
    arrays: BidArrays, now: float, params: Mapping[str, Any]
) -> tuple[FloatArray, dict[str, FloatArray], Any]:
    """The paper's rule, eqs. 5-7; it has no parameters and no state."""
    levels, parts = auction_levels(arrays, now)
    return levels, parts, None


#: The bidding rules by name.
RULES: dict[str, LevelFunction] = {"paper": paper_round, "plus": plus_round}


class Rule(Protocol):
    """A mutex's bidding rule as the arbiter sees it (:class:`PaperRule`, ``PlusRule``)."""

    name: str

    def prepare(self, arrays: BidArrays, now: float) -> dict[str, Any]:
        """The round's parameters besides the bids (plain values or numpy arrays)."""
        ...

    def commit(self, state: Any) -> None:
        """Take the state the round ended in (``RoundOutcome.state``)."""
        ...


class PaperRule:
    """Eqs. 5-7 as published: no parameters, no state."""

    name = "paper"

    def prepare(self, arrays: BidArrays, now: float) -> dict[str, Any]:
        return {}

    def commit(self, state: Any) -> None:
        pass


@dataclass(frozen=True, slots=True)
class RoundInput:
    """Everything one round's decision reads. ``tasks[i]`` owns row ``i`` of ``arrays``."""

    now: float
    resource: str
    incumbent: str | None
    rule: str
    params: Mapping[str, Any]
    arrays: BidArrays
    tasks: Sequence[str | None]

    def __len__(self) -> int:
        return len(self.arrays)

    def bids(self) -> list[dict[str, Any]]:
        a = self.arrays
        dl, tl, st = a.deadline.tolist(), a.time_left.tolist(), a.start.tolist()
        cols = [(c, a.kind(c), v.tolist(), a.higher_rows.get(c)) for c, v in a.values.items()]
        out = []
        for i, behavior in enumerate(a.behaviors):
            metrics = []
            for c, kind, vals, rows in cols:
                v = vals[i]
                if v == v:
                    high = bool(rows[i]) if rows is not None else a.higher[c]
                    metrics.append({"kind": kind, "value": v, "better": _better(high)})
            out.append(
                {
                    "behavior": behavior,
                    "task": self.tasks[i],
                    "metrics": metrics,
                    "deadline": None if dl[i] != dl[i] else dl[i],
                    "time_left": tl[i],
                    "start": None if st[i] != st[i] else st[i],
                }
            )
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (finite floats, strings, lists, dicts, ``None``)."""
        return {
            "now": self.now,
            "resource": self.resource,
            "incumbent": self.incumbent,
            "rule": self.rule,
            "params": plain(self.params),
            "columns": [[c, self.arrays.kind(c)] for c in self.arrays.values],
            "bids": self.bids(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RoundInput:
        """The input :meth:`to_dict` wrote (``ValueError`` naming a malformed bid)."""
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
        order = [c for c, _ in data.get("columns", [])]
        if set(order) == set(arrays.values):  # the recorded column order: same sums
            arrays = BidArrays(
                behaviors=arrays.behaviors,
                values={c: arrays.values[c] for c in order},
                higher={c: arrays.higher[c] for c in order},
                deadline=arrays.deadline,
                time_left=arrays.time_left,
                start=arrays.start,
                higher_rows=dict(arrays.higher_rows),
                kind_of=dict(arrays.kind_of),
            )
        return cls(
            now=float(data["now"]),
            resource=str(data["resource"]),
            incumbent=data.get("incumbent"),
            rule=str(data["rule"]),
            params=dict(data.get("params") or {}),
            arrays=arrays,
            tasks=[b.get("task") for b in raw],
        )


@dataclass(frozen=True, slots=True)
class RoundOutcome:
    """What a round decided: every row's level and contributions, and the winner."""

    winner: str | None
    index: int | None
    """Row of the winner in the input, ``None`` when nobody bid."""
    levels: FloatArray
    parts: Mapping[str, FloatArray]
    """Contribution columns (``"time"``: eq. 7; ``"plus:..."``: ABBRA-plus), NaN: absent."""
    state: Any = field(default=None, compare=False)
    """The rule's state after the round (its plan), for the live rule to keep."""

    def contributions(self, row: int) -> dict[str, float]:
        return {k: float(c[row]) for k, c in self.parts.items() if c[row] == c[row]}

    def to_dict(self) -> dict[str, Any]:
        return {
            "winner": self.winner,
            "index": self.index,
            "levels": self.levels.tolist(),
            "contributions": [self.contributions(i) for i in range(len(self.levels))],
        }

    def to_result(self, behaviors: Sequence[str]) -> AuctionResult:
        """As the scalar ``auction`` reports it (dicts by behavior id)."""
        return AuctionResult(
            winner=self.winner,
            levels=dict(zip(behaviors, self.levels.tolist(), strict=True)),
            contributions={b: self.contributions(i) for i, b in enumerate(behaviors)},
        )


def redecide(round_input: RoundInput) -> RoundOutcome:
    """Decide a round from its input alone (pure): the live path calls this too."""
    arrays = round_input.arrays
    if len(arrays) == 0:
        return RoundOutcome(None, None, np.zeros(0), {})
    level_function = RULES.get(round_input.rule)
    if level_function is None:
        raise ValueError(f"rule: unknown bidding rule {round_input.rule!r} (have {sorted(RULES)})")
    levels, parts, state = level_function(arrays, round_input.now, round_input.params)
    index = pick_index(levels, arrays.behaviors, round_input.incumbent)
    winner = None if index is None else arrays.behaviors[index]
    return RoundOutcome(winner, index, levels, parts, state)


def decide(
    rule: Rule, table: BidTable, now: float, resource: str, incumbent: str | None
) -> tuple[RoundInput, RoundOutcome]:
    """Decide one live round: prepare the rule's parameters, :func:`redecide`, commit."""
    params = rule.prepare(table.arrays, now) if len(table) else {}
    round_input = RoundInput(
        now, resource, incumbent, rule.name, params, table.arrays, TaskIds(table)
    )
    outcome = redecide(round_input)
    if len(table):
        rule.commit(outcome.state)
    return round_input, outcome


class TaskIds(Sequence[str | None]):
    """The task id of each row of a live table, looked up when read."""

    __slots__ = ("_table",)

    def __init__(self, table: BidTable) -> None:
        self._table = table

    def __len__(self) -> int:
        return len(self._table)

    def __getitem__(self, i: int) -> str | None:  # type: ignore[override]
        owner = self._table.owner(i)
        return None if owner is None else owner.task.id

    def __iter__(self) -> Iterator[str | None]:
        return (self[i] for i in range(len(self)))


def _better(high: bool) -> str:
    return "higher" if high else "lower"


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
