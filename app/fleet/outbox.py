"""What the fleet service tells the robots: task orders through JetStream, kept until
JetStream has them, and e-stops over core NATS.

An order (``assign``, ``cancel`` or ``revoke`` of one attempt of a task) is queued under its
``Nats-Msg-Id`` (``op:task:attempt``) and published at once when the link is up; one that
could not be published stays queued and goes out again on every dispatcher tick
(:meth:`Outbox.flush`), and JetStream's de-duplication window makes a repeat harmless.
E-stops and releases (``abbra.v1.stop.<id>|all``) go straight out: they never wait behind
orders in a stream.
"""

from __future__ import annotations

import contextlib
import logging
from datetime import UTC, datetime

from nats.aio.client import Client
from nats.js import JetStreamContext

from app.fleet import subjects
from app.fleet.records import FleetTask
from app.fleet.schemas import Order, OrderOp, Stop

log = logging.getLogger("abbra.fleet.outbox")

REVOKE_EVERY_S = 2.0
"""A stale plan entry is revoked at most this often (a heartbeat lists it 4 times a second)."""


class Outbox:
    def __init__(self) -> None:
        self.nc: Client | None = None
        self.js: JetStreamContext | None = None
        self.unsent: dict[str, tuple[str, Order]] = {}
        """Msg-Id -> (robot, order) of the orders JetStream has not confirmed yet."""
        self._revoked: dict[tuple[str, str, int], float] = {}

    def attach(self, nc: Client) -> JetStreamContext:
        self.nc, self.js = nc, nc.jetstream(timeout=2.0)
        return self.js

    def queue(self, robot: str, op: OrderOp, task: FleetTask) -> str:
        order = Order(
            op=op,
            task_id=task.id,
            attempt=task.attempt,
            task=task.order if op == "assign" else None,
            issued_at=datetime.now(UTC),
        )
        msg_id = f"{op}:{task.id}:{task.attempt}"
        self.unsent[msg_id] = (robot, order)
        return msg_id

    async def send_now(self, robot: str, op: OrderOp, task: FleetTask) -> None:
        await self._send(self.queue(robot, op, task))

    def revoke_stale(self, robot: str, task_id: str, attempt: int, mono: float) -> None:
        """``robot`` plans an attempt it should no longer have: tell it to drop it."""
        key = (robot, task_id, attempt)
        if mono - self._revoked.get(key, -1e9) < REVOKE_EVERY_S:
            return
        self._revoked[key] = mono
        order = Order(op="revoke", task_id=task_id, attempt=attempt, issued_at=datetime.now(UTC))
        self.unsent[f"revoke:{task_id}:{attempt}:{int(mono)}"] = (robot, order)

    async def flush(self) -> None:
        for msg_id in list(self.unsent):
            await self._send(msg_id)

    async def _send(self, msg_id: str) -> None:
        robot, order = self.unsent[msg_id]
        if self.js is None or self.nc is None or not self.nc.is_connected:
            return
        try:
            await self.js.publish(
                subjects.orders(robot), order.encode(), timeout=1.0,
                headers={"Nats-Msg-Id": msg_id},
            )  # fmt: skip
        except Exception as exc:
            log.debug("fleet: order %s held: %s", msg_id, exc)
            return
        self.unsent.pop(msg_id, None)

    async def stop(self, robot_id: str | None, stop: Stop, *, wait: bool = False) -> None:
        """Publish ``stop`` to one robot (``None``: all); ``wait``: raise if it cannot be
        published, and flush it out (at most 1 s)."""
        if self.nc is None:
            return
        subject = subjects.stop(robot_id) if robot_id else subjects.STOP_ALL
        try:
            await self.nc.publish(subject, stop.encode())
        except Exception:
            if wait:  # a person asked: say it did not go out
                raise
            return
        if wait:
            with contextlib.suppress(Exception):
                await self.nc.flush(1)
