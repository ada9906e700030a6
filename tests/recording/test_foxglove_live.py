"""A Foxglove client (websockets, subprotocol foxglove.sdk.v1) sees the channels and data."""

from __future__ import annotations

import asyncio
import json
import struct
import time
from collections.abc import Iterator

import pytest
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import InvalidStatus

from app.recording import CHANNELS, Frame, Recorder, Scan
from app.recording.frame import map_message
from app.recording.live import SUBPROTOCOL, FoxgloveLive

DEADLINE_S = 10.0


def frame(cycle: int) -> Frame:
    t = cycle * 0.05
    auction = {
        "resource": "drive", "winner": "t0:goto", "task": "kitchen",
        "bids": [{"behavior": "t0:goto", "task": "kitchen",
                  "metrics": [{"kind": "distance", "value": 3.0, "better": "lower"}],
                  "contributions": {"distance": 0.0}, "level": 0.0}],
    }  # fmt: skip
    return Frame(t, cycle, (1.0 + t, 2.0, 0.5), Scan((-1.0, 0.0, 1.0), (2.0, 3.0, 4.0)),
                 [auction])  # fmt: skip


@pytest.fixture
def live() -> Iterator[tuple[FoxgloveLive, Recorder]]:
    server = FoxgloveLive(port=0)
    rec = Recorder([server])
    rec.set_map(map_message([[0, 0, 10, 0]], [("green", "green", (3.0, 4.0))])[1])
    try:
        yield server, rec
    finally:
        rec.close()


async def _advertised(ws: ClientConnection) -> dict[str, dict]:
    channels: dict[str, dict] = {}
    async with asyncio.timeout(DEADLINE_S):
        while set(channels) != set(CHANNELS):
            msg = await ws.recv()
            if isinstance(msg, str):
                data = json.loads(msg)
                if data["op"] == "advertise":
                    channels.update({c["topic"]: c for c in data["channels"]})
    return channels


async def _receive(ws: ClientConnection, rec: Recorder, wanted: dict[int, str]) -> dict[str, dict]:
    """Push frames (a bounded number) until a message arrived for every subscription."""
    got: dict[str, dict] = {}
    end = time.monotonic() + DEADLINE_S
    cycle = 0
    while set(got) != set(wanted.values()) and time.monotonic() < end and cycle < 2000:
        rec.record(frame(cycle))
        cycle += 1
        try:
            msg = await asyncio.wait_for(ws.recv(), 0.05)
        except TimeoutError:
            continue
        if isinstance(msg, bytes) and msg[0] == 0x01:
            sub_id, _log_time = struct.unpack_from("<IQ", msg, 1)
            got[wanted[sub_id]] = json.loads(msg[13:])
    return got


async def test_a_client_gets_advertise_and_real_messages(
    live: tuple[FoxgloveLive, Recorder],
) -> None:
    server, rec = live
    async with connect(f"ws://127.0.0.1:{server.port}", subprotocols=[SUBPROTOCOL]) as ws:  # type: ignore[list-item]
        assert ws.subprotocol == SUBPROTOCOL
        channels = await _advertised(ws)
        for topic, (name, _) in CHANNELS.items():
            assert channels[topic]["schemaName"] == name
            assert channels[topic]["encoding"] == "json"
            assert json.loads(channels[topic]["schema"])["title"] == name
        topics = ["/robot/pose", "/robot/scan", "/auctions", "/map"]
        subs = [{"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(topics)]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        got = await _receive(ws, rec, dict(enumerate(topics)))
    assert set(got) == set(topics)
    assert got["/robot/pose"]["frame_id"] == "map" and "cycle" in got["/robot/pose"]
    assert got["/robot/scan"]["ranges"] == [2.0, 3.0, 4.0]
    assert got["/auctions"]["winner"] == "t0:goto"
    assert [e["id"] for e in got["/map"]["entities"]] == ["walls", "object:green"]


async def test_with_a_token_the_gate_refuses_strangers_and_relays_the_rest() -> None:
    server = FoxgloveLive(port=0, token="s3cret")
    rec = Recorder([server])
    try:
        url = f"ws://127.0.0.1:{server.port}"
        with pytest.raises(InvalidStatus) as refused:
            async with connect(url, subprotocols=[SUBPROTOCOL]):  # type: ignore[list-item]
                pass
        assert refused.value.response.status_code == 401
        with pytest.raises(InvalidStatus):
            async with connect(url + "/?token=wrong", subprotocols=[SUBPROTOCOL]):  # type: ignore[list-item]
                pass
        async with connect(url + "/?token=s3cret", subprotocols=[SUBPROTOCOL]) as ws:  # type: ignore[list-item]
            channels = await _advertised(ws)
            sub = {"id": 7, "channelId": channels["/robot/pose"]["id"]}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [sub]}))
            got = await _receive(ws, rec, {7: "/robot/pose"})
        assert got["/robot/pose"]["pose"]["position"]["y"] == 2.0
        headers = {"Authorization": "Bearer s3cret"}
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=headers) as ws:  # type: ignore[list-item]
            assert set(await _advertised(ws)) == set(CHANNELS)
    finally:
        rec.close()


def test_with_nobody_subscribed_the_writer_builds_no_frames() -> None:
    server = FoxgloveLive(port=0)
    built: list[int] = []

    def convert(item: Frame) -> Frame:
        built.append(item.cycle)
        return item

    rec = Recorder([server], convert=convert, lossless=True)
    try:
        assert server.idle
        for i in range(20):
            rec.record(frame(i))
    finally:
        rec.close()
    assert built == []


async def test_the_gate_speaks_only_the_sdk_subprotocol() -> None:
    server = FoxgloveLive(port=0, token="s3cret")
    try:
        url = f"ws://127.0.0.1:{server.port}/?token=s3cret"
        with pytest.raises(InvalidStatus):
            async with connect(url, subprotocols=["foxglove.websocket.v1"]):  # type: ignore[list-item]
                pass
    finally:
        server.close()
