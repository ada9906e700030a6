"""One cross-robot bid round over NATS: offer a task to every live agent, collect quotes.

The fleet publishes one :class:`~app.fleet.schemas.BidRequest` on ``abbra.v1.bid`` with a
private reply inbox and collects :class:`~app.fleet.schemas.BidReply` messages until every
expected robot has answered or the round's deadline passes (a robot that is too slow simply
does not take part). :func:`winner` applies :func:`app.fleet.schedule.award` to the quotes.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
import time
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

from nats.aio.client import Client
from nats.aio.msg import Msg
from pydantic import ValidationError

from app.fleet import subjects
from app.fleet.schedule import Offer, award
from app.fleet.schemas import BidReply, BidRequest, TaskOrder, decode

ROUND_S = 0.5


@dataclass(frozen=True, slots=True)
class RoundResult:
    replies: list[BidReply]
    latency_s: float
    """From the request to the last reply counted (or to the deadline)."""


async def bid_round(
    nc: Client,
    task: TaskOrder,
    *,
    expected: set[str],
    exclude: list[str] | None = None,
    only: str | None = None,
    timeout_s: float = ROUND_S,
) -> RoundResult:
    """The replies of the robots in ``expected`` (the live ones) that answered in time."""
    t0 = time.perf_counter()
    if not expected or not nc.is_connected:
        return RoundResult([], 0.0)
    round_id = secrets.token_hex(6)
    replies: dict[str, BidReply] = {}
    done = asyncio.Event()

    async def collect(msg: Msg) -> None:
        try:
            reply = decode(BidReply, msg.data)
        except ValidationError:
            return
        if reply.round == round_id and reply.robot_id in expected:
            replies[reply.robot_id] = reply
            if len(replies) >= len(expected):
                done.set()

    inbox = nc.new_inbox()
    sub = await nc.subscribe(inbox, cb=collect)
    try:
        req = BidRequest(
            round=round_id,
            task=task,
            exclude=exclude or [],
            only=only,
            reply_by=datetime.now(UTC) + timedelta(seconds=timeout_s),
        )
        await nc.publish(subjects.BID, req.encode(), reply=inbox)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(done.wait(), timeout_s)
    finally:
        with contextlib.suppress(Exception):
            await sub.unsubscribe()
    return RoundResult(list(replies.values()), time.perf_counter() - t0)


def winner(replies: list[BidReply], now: datetime, speed: float = 1.0) -> BidReply | None:
    """The best able bidder by :func:`app.fleet.schedule.award` (``None``: nobody can);
    ``speed`` puts wall seconds on the robots' clock, where ``marginal_s`` is."""
    able = {r.robot_id: r for r in replies if r.ok}
    offers = [
        Offer(
            r.robot_id,
            None if r.eta_at is None else (r.eta_at - now).total_seconds() * speed,
            r.marginal_s,
            r.feasible,
            r.open_tasks,
        )
        for r in able.values()
    ]
    best = award(offers, 0.0)
    return None if best is None else able[best.robot_id]
