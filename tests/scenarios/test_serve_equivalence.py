"""``abbra serve --scenario FILE`` and ``abbra scenario run FILE`` are the same loop: the same
completion order (and times) for the same file and seed, ``after`` + ``at_s`` included."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import httpx
import pytest

from app.api.app import create_app
from app.runtime.factory import build_loop
from app.scenarios.loader import load_scenario
from app.scenarios.runner import run_scenario
from app.settings import Settings

CHAIN = """
name = "chain"
seed = 3
duration_s = 120
[world]
size = [12.0, 8.0]
walls = [[6.0, 0.0, 6.0, 5.0]]
[robot]
pose = [1.0, 1.0, 0.0]
[[tasks]]
label = "a"
kind = "goto"
target = [9.0, 2.0]
[[tasks]]
label = "b"
kind = "goto"
target = [2.0, 6.0]
after = "a"
at_s = 30.0
deadline_s = 60
[[tasks]]
label = "c"
kind = "goto"
target = [10.0, 6.5]
at_s = 3.0
[[tasks]]
label = "d"
kind = "goto"
target = [3.0, 3.0]
after = "c"
"""


def source_of(name: str, tmp_path: Path) -> str:
    """A bundled scenario's name, or the path of the chain file written for the test."""
    if name != "chain":
        return name
    path = tmp_path / "chain.toml"
    path.write_text(CHAIN)
    return str(path)


async def served_order(name_or_path: str, tmp_path: Path) -> list[tuple[str, float]]:
    settings = Settings(driver="sim", scenario=name_or_path, db=str(tmp_path / "s.db"),
                        web_dir=str(tmp_path / "none"))  # fmt: skip
    loop = build_loop(settings)
    app = create_app(settings, loop=loop, run_loop=False)
    duration = load_scenario(name_or_path).duration_s
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://s") as client:
            schedule = loop.schedule
            assert schedule is not None
            while loop.now <= duration and (len(schedule) or loop.state.tasks):
                await loop.step()
            await loop.store.flush()
            tasks = (await client.get("/api/v1/tasks")).json()
            clock = (await client.get("/api/v1/time")).json()
    assert clock["period_s"] == load_scenario(name_or_path).control_period_s  # the file's
    done = sorted((t for t in tasks if t["status"] == "completed"), key=lambda t: t["completed_t"])
    return [(t["label"], t["completed_t"]) for t in done]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["chain", "paper-2.2", "paper-3.2"])
async def test_serve_and_run_complete_in_the_same_order(name: str, tmp_path: Path) -> None:
    source = source_of(name, tmp_path)
    ran = await asyncio.to_thread(run_scenario, load_scenario(source))  # its own event loop
    completed = [(t.label, t.completed_t) for t in ran.tasks if t.status == "completed"]
    completed.sort(key=lambda lt: lt[1] or 0.0)
    served = await served_order(source, tmp_path)
    assert [label for label, _ in served] == ran.order
    assert served == [(label, round(t or 0.0, 4)) for label, t in completed]
    if name == "chain":
        rows = {t.label: t for t in ran.tasks}
        assert ran.order == ["c", "a", "d", "b"]
        assert rows["d"].requested_t == rows["c"].completed_t  # after: the moment c completed
        assert rows["b"].requested_t == 30.0 > (rows["a"].completed_t or 0.0)  # after + at_s


async def served_in_process_order(source: str, tmp_path: Path) -> list[tuple[str, float]]:
    """``abbra serve --scenario`` as it runs: the loop in its own process, paced (at 100 x
    real time), read over HTTP until every scenario task is final or the run's time is up."""
    scenario = load_scenario(source)
    settings = Settings(driver="sim", scenario=source, db=str(tmp_path / "p.db"), speed=100.0,
                        web_dir=str(tmp_path / "none"))  # fmt: skip
    app = create_app(settings)
    final = {"completed", "missed", "failed", "cancelled"}
    async with app.router.lifespan_context(app):
        assert type(app.state.shell.loop).__name__ == "LoopProcess"
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://s") as client:
            deadline = time.monotonic() + 60.0
            while True:
                tasks = (await client.get("/api/v1/tasks")).json()
                t = (await client.get("/api/v1/time")).json()["t"]
                ended = len([x for x in tasks if x["status"] in final]) == len(scenario.tasks)
                if ended or t > scenario.duration_s:
                    break
                assert time.monotonic() < deadline, "the served scenario did not finish"
                await asyncio.sleep(0.1)
    done = sorted((t for t in tasks if t["status"] == "completed"), key=lambda t: t["completed_t"])
    return [(t["label"], t["completed_t"]) for t in done]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["chain", "paper-2.2"])
async def test_the_served_loop_process_completes_as_the_run_does(name: str, tmp_path: Path) -> None:
    source = source_of(name, tmp_path)
    ran = await asyncio.to_thread(run_scenario, load_scenario(source))
    completed = sorted(
        ((t.label, round(t.completed_t or 0.0, 4)) for t in ran.tasks if t.status == "completed"),
        key=lambda lt: lt[1],
    )
    assert await served_in_process_order(source, tmp_path) == completed
