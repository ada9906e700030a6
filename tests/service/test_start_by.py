"""A "start by" deadline (paper phase 2, a scenario's ``deadline_reading = "start"``) as the
API shows it: met once the task has started in time, however late it finishes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx

from app.api.app import create_app
from app.runtime.factory import build_loop
from app.runtime.taskrecord import TaskRecord
from app.settings import Settings
from tests.service.conftest import Service

TWO_WAYS = """
name = "start-by"
seed = 5
duration_s = 200
map_known = true
late_policy = "escalate"
deadline_reading = "start"
[world]
size = [20.0, 15.0]
[robot]
pose = [10.0, 7.5, 0.0]
[[tasks]]
label = "east"
kind = "goto"
target = [19.0, 7.5]
deadline_s = 3
[[tasks]]
label = "west"
kind = "goto"
target = [1.0, 7.5]
deadline_s = 3
"""


async def test_a_start_by_deadline_is_met_by_starting_in_time_not_by_finishing(
    tmp_path: Path,
) -> None:
    path = tmp_path / "start-by.toml"
    path.write_text(TWO_WAYS)
    settings = Settings(driver="sim", scenario=str(path), db=str(tmp_path / "s.db"),
                        web_dir=str(tmp_path / "none"), recent_tasks=1)  # fmt: skip
    loop = build_loop(settings)
    app = create_app(settings, loop=loop, run_loop=False)
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://s") as client:

            async def tasks() -> dict[str, dict[str, Any]]:
                return {t["label"]: t for t in (await client.get("/api/v1/tasks")).json()}

            streamed: list[str] = []  # the stream's task messages carry the first win
            while loop.now < 5.0:  # past both deadlines: one robot, so one of them waits
                await loop.step()
                won = (e for e in loop.state.events if e.stream and e.event["kind"] == "won")
                streamed += [e.task.spec.label for e in won]
            now = await tasks()
            first, waiting = sorted(now.values(), key=lambda t: t["started_t"] is None)
            assert first["started_t"] is not None and first["started_t"] <= first["deadline_t"]
            assert first["late"] is False and first["estimate"]["feasible"] is True
            assert waiting["started_t"] is None and waiting["late"] is True
            assert waiting["estimate"]["feasible"] is False and waiting["slack_s"] < 0
            assert streamed == [first["label"]]
            while loop.now < 200.0 and loop.state.tasks:
                await loop.step()
            await loop.store.flush()
            done = await tasks()
            stored = await loop.store.get_task(str(first["id"]))
    assert stored is not None  # read back (a restart): the start comes from its "won" event
    back = TaskRecord.from_stored(stored.data, stored.events, loop.clock)
    assert back.started_t is not None and abs(back.started_t - first["started_t"]) < 1e-3
    one, other = done[first["label"]], done[waiting["label"]]
    assert one["status"] == other["status"] == "completed"
    assert one["reading"] == other["reading"] == "start"
    assert one["completed_t"] > one["deadline_t"] and one["late"] is False  # started in time
    assert other["started_t"] > other["deadline_t"] and other["late"] is True
    # one of the two is read from its store row (one recent task in RAM), with no events
    assert one["started_t"] == first["started_t"]


async def test_a_post_can_ask_for_a_start_by_deadline(svc: Service) -> None:
    await svc.cycles(1)  # a reading of the robot: the estimate's start
    far = {"kind": "goto", "target": {"x": 18.0, "y": 13.0}, "deadline_s": 2}
    finish = (await svc.post(far)).json()
    start = (await svc.post({**far, "reading": "start"})).json()
    assert finish["reading"] == "finish" and finish["estimate"]["feasible"] is False
    assert start["reading"] == "start" and start["estimate"]["feasible"] is True  # can start
    bad = await svc.post({**far, "reading": "later"})
    assert bad.status_code == 422 and bad.json()["field"] == "reading"
