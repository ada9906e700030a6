"""The service side: winners history over HTTP, ``--record`` and ``--foxglove`` on the loop."""

from __future__ import annotations

import json
from pathlib import Path

from websockets.asyncio.client import connect

from app.recording import read_messages, recording_files, replay
from app.recording.live import SUBPROTOCOL
from app.recording.reader import channel_schemas
from tests.recording.test_foxglove_live import _advertised
from tests.service.conftest import open_service

GOTO = {"kind": "goto", "target": {"x": 4.0, "y": 2.0}, "label": "near"}


async def test_the_winners_history_reaches_back_and_filters(tmp_path: Path) -> None:
    async with open_service(tmp_path) as svc:
        r = await svc.post(GOTO)
        assert r.status_code == 201
        task_id = r.json()["id"]
        await svc.run_until(lambda: svc.task(task_id).status == "completed")
        await svc.cycles(2)
        got = (await svc.client.get("/api/v1/auctions")).json()
        drive = [c for c in got if c["resource"] == "drive"]
        assert {"t", "resource", "task", "behavior"} <= set(drive[0])
        held = [c for c in drive if c["task"] == "near"]
        assert held and held[0]["behavior"] == "goto" and held[0]["task_id"] == task_id
        assert drive[-1]["task"] is None  # released when the task completed
        t_won = held[0]["t"]
        later = (await svc.client.get("/api/v1/auctions", params={"since": t_won + 1e-6})).json()
        assert all(c["t"] > t_won for c in later)
        only = (await svc.client.get("/api/v1/auctions", params={"resource": "drive"})).json()
        assert only == drive
        bad = await svc.client.get("/api/v1/auctions", params={"resource": "jetpack"})
        assert (
            bad.status_code == 422 and bad.json()["field"] == "resource"
        )  # query fields are named like body fields
        assert (await svc.client.get("/api/v1/auctions?since=soon")).status_code == 422


async def test_serve_records_rotating_files_that_replay(tmp_path: Path) -> None:
    rec_dir = tmp_path / "rec"
    async with open_service(tmp_path, record_dir=str(rec_dir), record_max_s=2.0) as svc:
        task_id = (await svc.post(GOTO)).json()["id"]
        await svc.run_until(lambda: svc.task(task_id).status == "completed")
        await svc.cycles(5)
        cycles = svc.loop.cycles
    files = recording_files(rec_dir)
    assert len(files) >= 2  # more than 2 s of robot time
    schemas = channel_schemas(files[0])
    assert schemas["/robot/pose"] == ("json", "foxglove.PoseInFrame", "jsonschema")
    assert schemas["/arbiter/input"] == ("json", "abbra.ArbiterInput", "jsonschema")
    assert all(any(r.topic == "/map" for r in read_messages(f, ["/map"])) for f in files)
    report = replay(rec_dir)
    assert report.cycles == cycles and report.rounds > 0 and report.differences == 0
    kinds = {r.message["kind"] for r in read_messages(rec_dir, ["/tasks"])}
    assert {"accepted", "active", "won", "completed"} <= kinds


async def test_serve_foxglove_advertises_the_channels(tmp_path: Path) -> None:
    async with open_service(tmp_path, foxglove=True, foxglove_port=0) as svc:
        port = svc.app.state.recording.live.port
        await svc.cycles(3)
        async with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:  # type: ignore[list-item]
            channels = await _advertised(ws)
            assert channels["/robot/pose"]["schemaName"] == "foxglove.PoseInFrame"
            schema = json.loads(channels["/auctions"]["schema"])
            assert schema["title"] == "abbra.Auction"


def test_foxglove_leaves_loopback_only_behind_the_token(tmp_path: Path) -> None:
    from app.serve import check_settings
    from app.settings import Settings

    def problem(**kw: object) -> str | None:
        return check_settings(Settings(db=str(tmp_path / "x.db"), foxglove=True, **kw))

    assert problem() is None
    refused = problem(foxglove_host="0.0.0.0")
    assert refused is not None and refused.startswith("--foxglove-host")
    assert problem(foxglove_host="0.0.0.0", api_token="t0ken") is None
    assert problem(foxglove_host="0.0.0.0", insecure=True) is None
