"""The fleet's NATS subjects and JetStream names, version 1 (one place; nothing else spells them).

Every subject starts with ``abbra.v1`` so a second protocol version can run beside this one on
the same server. ``<robot>`` is a robot id: one NATS token (letters, digits, ``_`` and ``-``).

============================  ===========  ===============  =================================
subject                       transport    from -> to       message (``app.fleet.schemas``)
============================  ===========  ===============  =================================
``abbra.v1.hb.<robot>``       core         agent -> fleet   :class:`Heartbeat` (4 Hz)
``abbra.v1.bid``              request      fleet -> agents  :class:`BidRequest` / :class:`BidReply`
``abbra.v1.cmd.<robot>``      JetStream    fleet -> agent   :class:`Order` (assign/revoke/cancel)
``abbra.v1.evt.<robot>``      JetStream    agent -> fleet   :class:`TaskEvent`
``abbra.v1.stop.<robot>``     core         fleet -> agent   :class:`Stop` (e-stop / release)
``abbra.v1.stop.all``         core         fleet -> agents  :class:`Stop` for every robot
============================  ===========  ===============  =================================

Streams: ``ABBRA_CMD`` holds ``abbra.v1.cmd.>`` and each robot reads it through its own durable
pull consumer ``robot-<robot>`` (filtered to its subject, explicit acks), so orders wait for an
agent that is away. ``ABBRA_EVT`` holds ``abbra.v1.evt.>``, read by the fleet service's durable
consumer ``fleet``; an agent's events wait there while the service is down. Both use file
storage and a de-duplication window, and every publish carries a ``Nats-Msg-Id``, so an agent
or a service that re-sends after a reconnect does not duplicate anything.
"""

from __future__ import annotations

import re

PREFIX = "abbra.v1"
BID = f"{PREFIX}.bid"
STOP_ALL = f"{PREFIX}.stop.all"
HEARTBEATS = f"{PREFIX}.hb.*"

CMD_STREAM = "ABBRA_CMD"
CMD_SUBJECTS = f"{PREFIX}.cmd.>"
EVT_STREAM = "ABBRA_EVT"
EVT_SUBJECTS = f"{PREFIX}.evt.>"
FLEET_CONSUMER = "fleet"
DEDUPE_WINDOW_S = 120.0

_ROBOT_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_robot_id(robot_id: str) -> str:
    """``robot_id`` if it is one NATS token of letters, digits, ``_`` and ``-``; else ValueError."""
    if not _ROBOT_ID.match(robot_id):
        raise ValueError(
            f"robot-id: {robot_id!r} must be 1-64 letters, digits, '_' or '-' (a NATS token)"
        )
    return robot_id


def heartbeat(robot_id: str) -> str:
    return f"{PREFIX}.hb.{robot_id}"


def orders(robot_id: str) -> str:
    return f"{PREFIX}.cmd.{robot_id}"


def events(robot_id: str) -> str:
    return f"{PREFIX}.evt.{robot_id}"


def stop(robot_id: str) -> str:
    return f"{PREFIX}.stop.{robot_id}"


def robot_consumer(robot_id: str) -> str:
    return f"robot-{robot_id}"


def robot_of(subject: str) -> str:
    """The robot id at the end of a per-robot subject."""
    return subject.rsplit(".", 1)[-1]
