"""The recording's channels live, over ``foxglove-sdk``'s WebSocket server.

:class:`FoxgloveLive` is a recorder sink: the writer thread hands it the same encoded
messages it writes to files, and it logs them on ``foxglove.Channel`` objects of a private
``foxglove.Context`` (JSON encoding, the same JSON schemas), which the SDK's server
(subprotocol ``foxglove.sdk.v1``) advertises and sends to subscribed clients. The map is
sent again to every client that subscribes to ``/map``, so a late joiner sees the walls.

The SDK's server has no authentication of its own. With an API token set, it listens on
an ephemeral loopback port and :class:`~app.recording.gate.TokenGate` takes the public
port: it admits a client only with ``Authorization: Bearer <token>`` or ``?token=`` and
relays its frames to the SDK's server.
"""

from __future__ import annotations

import logging
from typing import Any

import foxglove
from foxglove.websocket import Capability, ChannelView, Client, ServerListener

from app.recording.schemas import CHANNELS, MAP, schema_bytes

log = logging.getLogger("abbra.recording.live")

SUBPROTOCOL = "foxglove.sdk.v1"


class _Listener(ServerListener):
    """Sends the map to each client that subscribes to ``/map``."""

    def __init__(self, live: FoxgloveLive) -> None:
        self.live = live

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        if channel.topic == MAP:
            self.live.resend_map()


class FoxgloveLive:
    """A sink that serves every ABBRA channel to Foxglove clients."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, token: str | None = None) -> None:
        self.context = foxglove.Context()
        self.channels: dict[str, foxglove.Channel] = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=name, encoding="jsonschema", data=schema_bytes(topic)),
                message_encoding="json",
                context=self.context,
            )
            for topic, (name, _) in CHANNELS.items()
        }
        self._map: tuple[bytes, int] | None = None
        self._last: dict[str, int] = dict.fromkeys(CHANNELS, 0)
        inner_host, inner_port = (host, port) if token is None else ("127.0.0.1", 0)
        self.server = foxglove.start_server(
            name="abbra",
            host=inner_host,
            port=inner_port,
            context=self.context,
            capabilities=[Capability.Time],
            server_listener=_Listener(self),
        )
        self.gate: Any = None
        if token is not None:
            from app.recording.gate import TokenGate

            self.gate = TokenGate(host, port, upstream_port=self.server.port, token=token)
        self.host = host

    @property
    def idle(self) -> bool:
        return not any(ch.has_sinks() for ch in self.channels.values())

    @property
    def port(self) -> int:
        """The port clients connect to."""
        return self.gate.port if self.gate is not None else self.server.port

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        t = max(log_time_ns, self._last[topic])
        self._last[topic] = t
        self.channels[topic].log(data, log_time=t)
        if topic == "/robot/pose":
            self.server.broadcast_time(t)

    def set_map(self, data: bytes, log_time_ns: int) -> None:
        self._map = (data, log_time_ns)
        self.resend_map()

    def resend_map(self) -> None:
        if self._map is not None:
            data, ns = self._map
            self.write(MAP, ns, data)

    def close(self) -> None:
        if self.gate is not None:
            self.gate.close()
        self.server.stop()
        for ch in self.channels.values():
            ch.close()
