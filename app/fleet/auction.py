"""One cross-robot bid round over NATS: offer a task to every live agent, collect quotes.

The fleet publishes one :class:`~app.fleet.schemas.BidRequest` on ``abbra.v1.bid`` with a
private reply inbox and collects :class:`~app.fleet.schemas.BidReply` messages until every
expected robot has answered or the round's deadline passes (a robot that is too slow simply
does not take part). :func:`winner` applies :func:`app.fleet.allocation.award` to the quotes.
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
from app.fleet.allocation import ONLINE, Bid, award
from app.fleet.routes import INF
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


#: The service's award rule: the online benchmark's (:data:`app.fleet.allocation.ONLINE`:
#: marginal travel plus 0.2 s per second until the task is done).
RULE = ONLINE.rule


def winner(replies: list[BidReply], now: datetime, speed: float = 1.0) -> BidReply | None:
    """The best bid by :func:`app.fleet.allocation.award` among the feasible ones; when none
    is feasible, the able robot that would finish it soonest (least late); ``None`` when no
    robot can do it at all. ``speed`` puts wall seconds on the robots' clock."""
    able = {r.robot_id: r for r in replies if r.ok}

    def eta(r: BidReply) -> float:
        return INF if r.eta_at is None else (r.eta_at - now).total_seconds() * speed

    bids = [
        Bid(
            r.robot_id, "", True, eta(r),
            INF if r.marginal_s is None else r.marginal_s,
            INF if r.min_slack_s is None else r.min_slack_s,
            busy=r.busy_s,
        )
        for r in able.values()
        if r.feasible
    ]  # fmt: skip
    best = award(bids, RULE, 0.0)
    if best is not None:
        return able[best.robot]
    late = sorted(able.values(), key=lambda r: (eta(r), r.busy_s, r.robot_id))
    return late[0] if late else None
