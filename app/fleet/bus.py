"""Connecting to NATS and declaring the fleet's JetStream streams and consumers.

:func:`connect` keeps trying (bounded by its ``give_up_s``, or forever for an agent that must
run while NATS is away) and returns a client that reconnects by itself for ever after, so a
restarted nats-server is picked up within about ``RECONNECT_WAIT_S``. :func:`ensure_streams`
declares ``ABBRA_CMD`` and ``ABBRA_EVT`` (idempotent: the first process to arrive creates them,
the others find them). :func:`robot_orders` and :func:`fleet_events` bind the durable pull
consumers the agents and the service read.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Awaitable, Callable

import nats
from nats.aio.client import Client
from nats.aio.msg import Msg
from nats.js import JetStreamContext
from nats.js.api import AckPolicy, ConsumerConfig, DeliverPolicy, StorageType, StreamConfig
from nats.js.errors import BadRequestError

from app.fleet import subjects

log = logging.getLogger("abbra.fleet.bus")

RECONNECT_WAIT_S = 0.25
STREAM_MAX_AGE_S = 7 * 24 * 3600.0
ORDER_ACK_WAIT_S = 10.0
"""An order the agent took but did not acknowledge (it died first) is delivered again after this."""


async def connect(
    url: str,
    name: str,
    *,
    give_up_s: float | None = 10.0,
    on_disconnect: Callable[[], Awaitable[None]] | None = None,
    on_reconnect: Callable[[], Awaitable[None]] | None = None,
) -> Client:
    """A connected client that reconnects for ever (``TimeoutError`` after ``give_up_s``)."""

    async def _disconnected() -> None:
        log.warning("%s: NATS link lost", name)
        if on_disconnect is not None:
            await on_disconnect()

    async def _reconnected() -> None:
        log.info("%s: NATS link back", name)
        if on_reconnect is not None:
            await on_reconnect()

    async def _error(exc: Exception) -> None:
        log.debug("%s: NATS: %s", name, exc)

    deadline = None if give_up_s is None else time.monotonic() + give_up_s
    while True:
        try:
            return await nats.connect(
                servers=[url],
                name=name,
                allow_reconnect=True,
                max_reconnect_attempts=-1,
                reconnect_time_wait=RECONNECT_WAIT_S,
                connect_timeout=1,
                ping_interval=1,
                max_outstanding_pings=2,
                disconnected_cb=_disconnected,
                reconnected_cb=_reconnected,
                error_cb=_error,
            )
        except Exception as exc:  # NoServersError, OSError, TimeoutError
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"nats: no server at {url} after {give_up_s} s") from exc
            await asyncio.sleep(RECONNECT_WAIT_S)


async def ensure_streams(js: JetStreamContext) -> None:
    for name, subject in (
        (subjects.CMD_STREAM, subjects.CMD_SUBJECTS),
        (subjects.EVT_STREAM, subjects.EVT_SUBJECTS),
    ):
        config = StreamConfig(
            name=name,
            subjects=[subject],
            storage=StorageType.FILE,
            duplicate_window=subjects.DEDUPE_WINDOW_S,
            max_age=STREAM_MAX_AGE_S,
        )
        try:
            await js.add_stream(config)
        except BadRequestError:  # exists with another config (an older version): keep it
            with contextlib.suppress(BadRequestError):
                await js.update_stream(config)


async def robot_orders(js: JetStreamContext, robot_id: str) -> JetStreamContext.PullSubscription:
    """The robot's durable consumer of its orders (created on first use)."""
    return await js.pull_subscribe(
        subjects.orders(robot_id),
        durable=subjects.robot_consumer(robot_id),
        stream=subjects.CMD_STREAM,
        config=ConsumerConfig(
            ack_policy=AckPolicy.EXPLICIT,
            deliver_policy=DeliverPolicy.ALL,
            ack_wait=ORDER_ACK_WAIT_S,
            max_ack_pending=10_000,
        ),
    )


async def fleet_events(js: JetStreamContext) -> JetStreamContext.PullSubscription:
    """The fleet service's durable consumer of every robot's task events."""
    return await js.pull_subscribe(
        subjects.EVT_SUBJECTS,
        durable=subjects.FLEET_CONSUMER,
        stream=subjects.EVT_STREAM,
        config=ConsumerConfig(
            ack_policy=AckPolicy.EXPLICIT,
            deliver_policy=DeliverPolicy.ALL,
            ack_wait=ORDER_ACK_WAIT_S,
            max_ack_pending=100_000,
        ),
    )


async def pull(sub: JetStreamContext.PullSubscription, batch: int, wait_s: float) -> list[Msg]:
    """The next messages of a pull consumer: waits up to ``wait_s`` for the first, then takes
    the ones the server says are already waiting behind it (up to ``batch``). A plain
    ``fetch(batch)`` would hold the first message until the whole batch came or the wait ran
    out."""
    try:
        msgs = await sub.fetch(1, timeout=wait_s)
    except Exception:  # nats.errors.TimeoutError when idle; link errors while NATS is away
        return []
    waiting = min(batch - 1, msgs[-1].metadata.num_pending or 0)
    if waiting > 0:
        with contextlib.suppress(Exception):
            msgs += await sub.fetch(waiting, timeout=1.0)
    return msgs
