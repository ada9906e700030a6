"""The agent: one robot's side of the fleet protocol (heartbeats, bids, orders, events, stops).

The robot itself (its control loop, driver and arbiter) sits behind a
:class:`~app.fleet.port.RobotPort` and runs whether or not NATS is there. Around it:

* heartbeats: the robot's state and predicted schedule on ``abbra.v1.hb.<id>``, 4 Hz;
* bids: it answers every ``abbra.v1.bid`` request with its own quote, before ``reply_by``;
* orders: it pulls ``abbra.v1.cmd.<id>`` through its durable consumer and acknowledges an
  ``assign`` only once the robot has committed the task (a crash before that means the order
  is delivered again); ``revoke`` and ``cancel`` end a task here;
* events: every task event goes into an outbox and is published to JetStream in order, each
  with its ``Nats-Msg-Id``; while NATS is away the outbox keeps them (bounded) and a
  reconnect replays them, so the fleet service catches up without duplicates;
* stops: ``abbra.v1.stop.<id>`` and ``abbra.v1.stop.all`` e-stop or release the robot.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
from collections import deque
from datetime import UTC, datetime
from typing import Literal

from nats.aio.client import Client
from nats.aio.msg import Msg
from nats.js import JetStreamContext
from pydantic import ValidationError

from app.fleet import bus, subjects
from app.fleet.port import Bid, LocalEvent, RobotPort
from app.fleet.schemas import (
    BidReply,
    BidRequest,
    Heartbeat,
    Order,
    Pose,
    Stop,
    TaskEvent,
    Velocity,
    decode,
)

log = logging.getLogger("abbra.fleet.agent")

HEARTBEAT_S = 0.25
OUTBOX_LIMIT = 100_000
"""Events kept while NATS is away; past this the oldest non-final ones would go first."""


class Agent:
    def __init__(
        self, robot: RobotPort, *, url: str, robot_id: str, heartbeat_s: float = HEARTBEAT_S
    ) -> None:
        self.robot = robot
        self.url = url
        self.robot_id = subjects.check_robot_id(robot_id)
        self.heartbeat_s = heartbeat_s
        self.boot = secrets.token_hex(6)
        self.outbox: deque[TaskEvent] = deque()
        self._outbox_ready = asyncio.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self.nc: Client | None = None
        self.js: JetStreamContext | None = None
        self._seq = 0
        self.orders_handled = 0

    # -- robot side --------------------------------------------------------------------
    def _on_event(self, ev: LocalEvent) -> None:
        """From any thread: queue the event for JetStream."""
        msg = TaskEvent(
            robot_id=self.robot_id,
            task_id=ev.task_id,
            attempt=ev.attempt,
            seq=ev.seq,
            kind=ev.kind,
            status=ev.status,
            at=ev.at,
            detail=ev.detail,
        )
        loop = self._loop
        if loop is None:
            return
        loop.call_soon_threadsafe(self._queue, msg)

    def _queue(self, msg: TaskEvent) -> None:
        if len(self.outbox) >= OUTBOX_LIMIT:
            self.outbox.popleft()
        self.outbox.append(msg)
        self._outbox_ready.set()

    # -- lifecycle ---------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> None:
        """Run until ``stop`` is set: the robot, and the link to NATS whenever there is one."""
        self._loop = asyncio.get_running_loop()
        await self.robot.start(self._on_event)
        link = asyncio.create_task(self._link(), name="agent-link")
        try:
            await stop.wait()
        finally:
            link.cancel()
            with contextlib.suppress(BaseException):
                await link
            if self.nc is not None:
                with contextlib.suppress(Exception):
                    await self._flush_outbox(timeout_s=1.0)
                with contextlib.suppress(Exception):
                    await self.nc.close()
            await self.robot.close()

    async def _link(self) -> None:
        nc = await bus.connect(self.url, f"agent-{self.robot_id}", give_up_s=None)
        self.nc = nc
        js = self.js = nc.jetstream(timeout=2.0)
        while True:
            try:
                await bus.ensure_streams(js)
                orders = await bus.robot_orders(js, self.robot_id)
                break
            except Exception as exc:  # JetStream not ready yet, or NATS away again
                log.debug("agent %s: streams not ready: %s", self.robot_id, exc)
                await asyncio.sleep(bus.RECONNECT_WAIT_S)
        await nc.subscribe(subjects.BID, cb=self._on_bid)
        await nc.subscribe(subjects.stop(self.robot_id), cb=self._on_stop)
        await nc.subscribe(subjects.STOP_ALL, cb=self._on_stop)
        tasks = [
            asyncio.create_task(self._heartbeats(nc), name="agent-heartbeat"),
            asyncio.create_task(self._orders(orders), name="agent-orders"),
            asyncio.create_task(self._publisher(js), name="agent-outbox"),
        ]
        try:
            await asyncio.gather(*tasks)
        finally:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    # -- heartbeats --------------------------------------------------------------------
    def heartbeat(self) -> Heartbeat:
        s = self.robot.status()
        self._seq += 1
        return Heartbeat(
            robot_id=self.robot_id,
            boot=self.boot,
            seq=self._seq,
            sent_at=datetime.now(UTC),
            speed=s.speed,
            mode=s.mode,
            fault=s.fault,
            pose=Pose(x=s.pose[0], y=s.pose[1], heading=s.pose[2]),
            velocity=Velocity(linear=s.velocity[0], angular=s.velocity[1]),
            driver=s.driver,
            resources=s.resources,
            plan=s.plan,
            path=s.path,
            link_buffered=len(self.outbox),
            drive_mps=s.drive_mps,
        )

    async def _heartbeats(self, nc: Client) -> None:
        subject = subjects.heartbeat(self.robot_id)
        while True:
            if nc.is_connected:
                with contextlib.suppress(Exception):
                    await nc.publish(subject, self.heartbeat().encode())
            await asyncio.sleep(self.heartbeat_s)

    # -- bids --------------------------------------------------------------------------
    async def _on_bid(self, msg: Msg) -> None:
        try:
            req = decode(BidRequest, msg.data)
        except ValidationError:
            return
        if self.robot_id in req.exclude or req.only not in (None, self.robot_id) or not msg.reply:
            return
        got = await self.robot.quote(req.task)
        if datetime.now(UTC) > req.reply_by:
            return  # too late to count: stay quiet rather than answer a closed round
        if isinstance(got, Bid):
            reply = BidReply(
                round=req.round,
                robot_id=self.robot_id,
                ok=True,
                eta_at=got.eta_at,
                marginal_s=got.marginal_s,
                feasible=got.feasible,
                open_tasks=got.open_tasks,
                min_slack_s=got.min_slack_s,
                busy_s=got.busy_s,
            )
        else:
            reply = BidReply(
                round=req.round,
                robot_id=self.robot_id,
                ok=False,
                reason=got.reason,
                field=got.field,
            )
        with contextlib.suppress(Exception):
            await msg.respond(reply.encode())

    # -- orders ------------------------------------------------------------------------
    async def _orders(self, sub: JetStreamContext.PullSubscription) -> None:
        while True:
            msgs = await bus.pull(sub, 32, 0.5)
            if not msgs and not (self.nc and self.nc.is_connected):
                await asyncio.sleep(bus.RECONNECT_WAIT_S)
            for msg in msgs:
                await self._order(msg)

    async def _order(self, msg: Msg) -> None:
        try:
            order = decode(Order, msg.data)
        except ValidationError:
            log.warning("agent %s: dropping a malformed order", self.robot_id)
            await msg.term()
            return
        if order.op == "assign" and order.task is not None:
            refusal = await self.robot.accept(order.task, order.attempt)
            if refusal is not None:
                self._queue(
                    TaskEvent(
                        robot_id=self.robot_id,
                        task_id=order.task_id,
                        attempt=order.attempt,
                        seq=1,
                        kind="failed",
                        status="failed",
                        at=datetime.now(UTC),
                        detail=f"refused: {refusal.reason}",
                    )
                )
        elif order.op in ("revoke", "cancel"):
            why: Literal["cancel", "revoke"] = "cancel" if order.op == "cancel" else "revoke"
            await self.robot.drop(order.task_id, order.attempt, why)
        self.orders_handled += 1
        with contextlib.suppress(Exception):
            await msg.ack()

    # -- events ------------------------------------------------------------------------
    async def _publisher(self, js: JetStreamContext) -> None:
        while True:
            await self._outbox_ready.wait()
            try:
                await self._flush_outbox()
            except Exception as exc:  # NATS away: keep the events, try again shortly
                log.debug("agent %s: outbox held (%d): %s", self.robot_id, len(self.outbox), exc)
                await asyncio.sleep(bus.RECONNECT_WAIT_S)

    async def _flush_outbox(self, timeout_s: float = 2.0) -> None:
        js = self.js
        if js is None:
            return
        subject = subjects.events(self.robot_id)
        while self.outbox:
            ev = self.outbox[0]
            await js.publish(
                subject, ev.encode(), timeout=timeout_s, headers={"Nats-Msg-Id": ev.msg_id}
            )
            self.outbox.popleft()
        self._outbox_ready.clear()

    # -- stops -------------------------------------------------------------------------
    async def _on_stop(self, msg: Msg) -> None:
        try:
            stop = decode(Stop, msg.data)
        except ValidationError:
            return
        if stop.action == "estop":
            await self.robot.estop()
        else:
            await self.robot.release()
        if msg.reply:
            with contextlib.suppress(Exception):
                await msg.respond(self.heartbeat().encode())
