"""Behaviors: the functional modules that bid for a resource and, when awarded, command it.

A behavior is a small class in the py_trees manner: the arbiter owns the template (ask for a
bid, run the auction, ask the winner for its command) and the behavior fills in hooks:

* :meth:`Behavior.offer` — the metrics it bids with this cycle (or ``None`` to sit out) and its
  estimated time to finish, computed from the immutable snapshot.
* :meth:`Behavior.command` — the command for its resource, only called when it won the round.
* :meth:`Behavior.done` — whether its goal state holds in the snapshot.
* :meth:`Behavior.awarded`, :meth:`Behavior.preempted`, :meth:`Behavior.retired` — lifecycle
  notifications: it won the resource, lost it to another bidder, or its goal ended.

Behaviors never actuate and never read the clock: the runtime actuates the commands the
arbiter returns, and ``now`` comes in as an argument.

Thousands of homogeneous behaviors (one class, one resource, each the only behavior of its
task) can bid in columns: a subclass overrides the class methods :meth:`Behavior.offer_batch`
(one :class:`BatchOffer` for all of them) and optionally :meth:`Behavior.done_batch`. The
arbiter then asks once per class and resource instead of once per behavior; ``offer`` and
``done`` remain the fallback (and the reference) when the batch hook raises or returns
``None``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import Better, Metric

if TYPE_CHECKING:
    from app.arbiter.goal import Goal


@dataclass(frozen=True, slots=True)
class Offer:
    """What a behavior bids with this cycle."""

    metrics: Sequence[Metric]
    time_left: float = 0.0
    """Estimated seconds until its goal is achieved if it ran from now."""


@dataclass(frozen=True, slots=True)
class BatchOffer:
    """What many behaviors of one class bid with this cycle, in columns (row i: behavior i).

    ``metrics[kind]`` holds one value per behavior (NaN: that behavior does not carry the
    kind this cycle); ``better[kind]`` is ``"lower"`` (default) or ``"higher"``;
    ``time_left`` is one estimate per behavior or one for all; ``bidding`` is false where a
    behavior sits out (its ``offer`` would have returned ``None``); ``estimate`` is what
    :meth:`Behavior.estimate` would say, per behavior (``None``: ``time_left`` where
    bidding, else 0).
    """

    metrics: Mapping[str, npt.ArrayLike]
    better: Mapping[str, Better] = field(default_factory=dict)
    time_left: npt.ArrayLike = 0.0
    bidding: npt.ArrayLike | None = None
    estimate: npt.ArrayLike | None = None


class Retirement(StrEnum):
    """Why a behavior stopped for good."""

    COMPLETED = "completed"
    """Its goal was achieved."""
    MISSED = "missed"
    """Its task missed a critical deadline and was dropped."""
    CANCELLED = "cancelled"
    """Its task was cancelled or removed."""
    FAILED = "failed"
    """It (or a sibling) raised an error; the task failed."""


class Behavior:
    """Base class of a bidding behavior on one resource.

    Subclasses override :meth:`offer`, :meth:`command` and usually :meth:`done`; the lifecycle
    hooks are optional. ``prerequisites`` are goals that must be achieved before this behavior
    bids (behavior chains); the arbiter adds them as sub-goals when the owning goal is added.
    """

    def __init__(
        self,
        id: str,
        resource: str,
        *,
        kind: str | None = None,
        prerequisites: Sequence[Goal] = (),
    ) -> None:
        self.id = id
        self.resource = resource
        self.kind = kind or type(self).__name__
        self.prerequisites: tuple[Goal, ...] = tuple(prerequisites)
        self.winning = False

    # -- hooks for subclasses -----------------------------------------------------------
    def offer(self, snapshot: Any, now: float) -> Offer | None:
        """Metrics and time to finish for this cycle, or ``None`` to not bid."""
        raise NotImplementedError

    def command(self, snapshot: Any, now: float) -> Any:
        """The command for :attr:`resource`; called only when this behavior won the round."""
        raise NotImplementedError

    def done(self, snapshot: Any, now: float) -> bool:
        """Whether this behavior's goal state holds. Default: never (the goal decides)."""
        return False

    def estimate(self, snapshot: Any, now: float, offered: float | None) -> float:
        """Seconds to finish, which the late rule judges. Default: the ``time_left`` it
        ``offered`` this cycle (0 when it did not bid)."""
        return 0.0 if offered is None else offered

    @classmethod
    def offer_batch(
        cls, behaviors: Sequence[Behavior], snapshot: Any, now: float
    ) -> BatchOffer | None:
        """Offers of many behaviors of this class at once; ``None`` (default): ask each."""
        return None

    @classmethod
    def done_batch(cls, behaviors: Sequence[Behavior], snapshot: Any, now: float) -> npt.ArrayLike:
        """:meth:`done` of many behaviors of this class at once (default: ask each)."""
        return np.array([b.done(snapshot, now) for b in behaviors], dtype=bool)

    @classmethod
    def batched(cls) -> bool:
        """Whether this class bids in columns (overrides :meth:`offer_batch`)."""
        return cls.offer_batch.__func__ is not Behavior.offer_batch.__func__  # type: ignore[attr-defined]

    def awarded(self, now: float) -> None:
        """It won the resource after not holding it."""

    def preempted(self, now: float) -> None:
        """It held the resource and another behavior won it."""

    def retired(self, why: Retirement, now: float) -> None:
        """Its goal ended; it will not be asked again."""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.id} on {self.resource}>"


class FunctionBehavior(Behavior):
    """A behavior from plain functions, handy in tests and small integrations."""

    def __init__(
        self,
        id: str,
        resource: str,
        offer: Callable[[Any, float], Offer | None],
        command: Callable[[Any, float], Any] = lambda s, n: None,
        done: Callable[[Any, float], bool] = lambda s, n: False,
        *,
        kind: str | None = None,
        prerequisites: Sequence[Goal] = (),
    ) -> None:
        super().__init__(id, resource, kind=kind, prerequisites=prerequisites)
        self._offer = offer
        self._command = command
        self._done = done
        self.log: list[tuple[str, float]] = []

    def offer(self, snapshot: Any, now: float) -> Offer | None:
        return self._offer(snapshot, now)

    def command(self, snapshot: Any, now: float) -> Any:
        return self._command(snapshot, now)

    def done(self, snapshot: Any, now: float) -> bool:
        return self._done(snapshot, now)

    def awarded(self, now: float) -> None:
        self.log.append(("awarded", now))

    def preempted(self, now: float) -> None:
        self.log.append(("preempted", now))

    def retired(self, why: Retirement, now: float) -> None:
        self.log.append((f"retired:{why.value}", now))


class FusionBehavior(Behavior):
    """An abstract behavior that bids for one resource and fuses its children's outputs.

    The children are modules, not goals: ``(snapshot, now) -> command`` callables that the
    fusion calls when it has won; ``fuse`` combines their outputs into one command. It bids
    with ``bidder``'s offer.
    """

    def __init__(
        self,
        id: str,
        resource: str,
        children: Sequence[Callable[[Any, float], Any]],
        fuse: Callable[[Sequence[Any]], Any],
        bidder: Callable[[Any, float], Offer | None],
        done: Callable[[Any, float], bool] = lambda s, n: False,
        *,
        kind: str | None = None,
        prerequisites: Sequence[Goal] = (),
    ) -> None:
        super().__init__(id, resource, kind=kind or "fusion", prerequisites=prerequisites)
        if not children:
            raise ValueError(f"fusion behavior {id!r} needs at least one child")
        self.children = tuple(children)
        self._fuse = fuse
        self._bidder = bidder
        self._done = done

    def offer(self, snapshot: Any, now: float) -> Offer | None:
        return self._bidder(snapshot, now)

    def command(self, snapshot: Any, now: float) -> Any:
        return self._fuse([child(snapshot, now) for child in self.children])

    def done(self, snapshot: Any, now: float) -> bool:
        return self._done(snapshot, now)
