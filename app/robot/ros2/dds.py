"""The DDS side of ROS 2: Cyclone DDS configuration, ROS 2's QoS profiles and topic names.

ROS 2 maps a topic ``/ns/cmd_vel`` to the DDS topic ``rt/ns/cmd_vel``; relative names get
the node's namespace, absolute ones (a leading ``/``) do not. Its QoS profiles, as rclcpp
and rclpy define them:

* default (``cmd_vel``, ``odom``): reliable, keep last 10, volatile;
* sensor data (``scan``): best effort, keep last 5, volatile;
* a latched map (``map_server``, ``slam_toolbox``): reliable, transient local, keep last 1.

A best-effort reader matches both reliable and best-effort writers, so ``odom``, ``scan``
and ``tf`` are read best effort; the map is read reliable and transient local so a map
published long before ABBRA started is delivered on discovery (a late joiner gets it).

:func:`cyclone_config` writes the participant's XML: one network interface (``lo`` by
default), multicast off and the peers listed (``127.0.0.1``), so discovery stays on this
machine unless told otherwise. ``Compatibility/IgnoreTypeInformation`` makes Cyclone match
on type names alone and skip XTypes type-information checks, which Fast DDS 3.x endpoints
otherwise fail (its type identifiers differ from Cyclone's for the same ROS message).
"""

from __future__ import annotations

import re
import threading
from collections.abc import Sequence
from typing import ClassVar
from xml.sax.saxutils import escape

from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.qos import Policy, Qos
from cyclonedds.util import duration

MAX_DOMAIN_ID = 232
"""ROS 2's domain ids are 0..232 on Linux (the UDP port formula runs out beyond)."""

_NAME = re.compile(r"^[A-Za-z_~][A-Za-z0-9_/~]*$|^/[A-Za-z0-9_/~]*$")


def default_qos(depth: int = 10) -> Qos:
    """rclcpp's default profile: reliable, keep last ``depth``, volatile."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.History.KeepLast(depth),
        Policy.Durability.Volatile,
    )


def sensor_qos(depth: int = 5) -> Qos:
    """rclcpp's sensor-data profile: best effort, keep last ``depth``, volatile."""
    return Qos(
        Policy.Reliability.BestEffort, Policy.History.KeepLast(depth), Policy.Durability.Volatile
    )


def latched_qos() -> Qos:
    """A latched topic (a map): reliable, transient local, keep last 1."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
        Policy.History.KeepLast(1),
        Policy.Durability.TransientLocal,
    )


def normalise_namespace(namespace: str) -> str:
    """``"robot1"``, ``"/robot1/"`` -> ``"/robot1"``; ``""`` or ``"/"`` -> ``""``."""
    ns = namespace.strip().strip("/")
    if ns and not _NAME.match(ns):
        raise ValueError(f"ros_namespace: {namespace!r} is not a valid ROS namespace")
    return f"/{ns}" if ns else ""


def dds_topic(name: str, namespace: str = "") -> str:
    """The DDS topic of the ROS topic ``name`` under ``namespace`` (``rt/ns/name``)."""
    if not name or not _NAME.match(name) or name.endswith("/") or "//" in name:
        raise ValueError(f"topic: {name!r} is not a valid ROS topic name")
    if name.startswith("/"):
        return "rt" + name
    return f"rt{normalise_namespace(namespace)}/{name}"


def cyclone_config(
    interface: str = "lo",
    peers: Sequence[str] = ("127.0.0.1",),
    *,
    multicast: bool | None = None,
    max_participant_index: int = 64,
) -> str:
    """The Cyclone DDS XML for one participant: which interface, which peers, multicast or not.

    With ``peers`` and no ``multicast`` the participant discovers by unicast to the peers'
    well-known ports only (participant indices 0..``max_participant_index``).
    """
    use_multicast = (not peers) if multicast is None else multicast
    peer_xml = "".join(f'<Peer address="{escape(p, {chr(34): "&quot;"})}"/>' for p in peers)
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain Id="any">'
        "<General>"
        f'<Interfaces><NetworkInterface name="{escape(interface, {chr(34): "&quot;"})}"/>'
        "</Interfaces>"
        f"<AllowMulticast>{'true' if use_multicast else 'false'}</AllowMulticast>"
        "</General>"
        "<Compatibility><IgnoreTypeInformation>1.15</IgnoreTypeInformation></Compatibility>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{int(max_participant_index)}</MaxAutoParticipantIndex>"
        f"<Peers>{peer_xml}</Peers></Discovery>"
        "</Domain></CycloneDDS>"
    )


class Participant:
    """One participant on a domain configured by ``config``; ``close()`` frees it.

    Cyclone DDS allows one domain instance per id in a process, and a participant created
    on it uses that instance's configuration. The first :class:`Participant` on an id
    creates the domain from ``config``; later ones in the same process (a test's peer and
    the driver) share it, and the last to close deletes it.
    """

    _domains: ClassVar[dict[int, tuple[Domain, int]]] = {}
    _lock: ClassVar[threading.Lock] = threading.Lock()

    def __init__(self, domain_id: int, config: str) -> None:
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise ValueError(f"ros_domain_id: {domain_id} must be in 0..{MAX_DOMAIN_ID}")
        self.domain_id = domain_id
        with self._lock:
            domain, users = self._domains.get(domain_id) or (Domain(domain_id, config), 0)
            self._domains[domain_id] = (domain, users + 1)
        self._open = True
        try:
            self.dp: DomainParticipant | None = DomainParticipant(domain_id)
        except Exception:
            self.dp = None
            self.close()
            raise

    @property
    def participant(self) -> DomainParticipant:
        if self.dp is None:
            raise RuntimeError("the DDS participant is closed")
        return self.dp

    def close(self) -> None:
        """Delete the participant (and with it its readers and writers); the domain if last."""
        dp, self.dp = self.dp, None
        if dp is not None:
            dp.__del__()
        with self._lock:
            if not self._open:
                return
            self._open = False
            domain, users = self._domains[self.domain_id]
            if users > 1:
                self._domains[self.domain_id] = (domain, users - 1)
            else:
                del self._domains[self.domain_id]
                domain.__del__()
