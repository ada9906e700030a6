"""Bounded memory: the loop keeps unfinished tasks and a bounded cache of finished ones; the
store answers for the rest, through the same routes."""

from __future__ import annotations

from pathlib import Path

from tests.service.conftest import Service, open_service


async def test_a_finished_task_reads_back_exactly_as_it_was(svc: Service) -> None:
    created = await svc.post({"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_s": 60})
    task_id = created.json()["id"]
    await svc.cycles(3)
    assert not svc.task(task_id).finished
    cancelled = (await svc.client.delete(f"/api/v1/tasks/{task_id}")).json()
    assert (await svc.client.get(f"/api/v1/tasks/{task_id}")).json() == cancelled
    events = (await svc.client.get(f"/api/v1/tasks/{task_id}/events")).json()
    assert events[0]["kind"] == "accepted" and events[-1]["kind"] == "cancelled"
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    page = await svc.client.get("/api/v1/tasks", params={"status": "cancelled"})
    assert page.headers["x-total-count"] == "1" and page.json() == [cancelled]


async def test_old_finished_tasks_leave_memory_and_are_read_from_the_store(
    tmp_path: Path,
) -> None:
    async with open_service(tmp_path, recent_tasks=3) as svc:
        ids = [
            (await svc.post({"kind": "goto", "target": {"x": 4, "y": 2}, "label": f"t{i}"})).json()[
                "id"
            ]
            for i in range(20)
        ]
        await svc.cycles(1)
        answers = [(await svc.client.delete(f"/api/v1/tasks/{i}")).json() for i in ids[:15]]
        await svc.cycles(1)
        table = svc.loop.table
        assert table.active_count == 5
        assert [t for t in ids[:15] if table.get(t) is not None] == ids[12:15]  # the cache
        state = svc.loop.state
        assert len(state.tasks) == 5 and list(state.recent) == ids[12:15]
        old = ids[0]
        got = (await svc.client.get(f"/api/v1/tasks/{old}")).json()
        assert got == answers[0] and got["status"] == "cancelled"
        events = (await svc.client.get(f"/api/v1/tasks/{old}/events")).json()
        assert events[0]["kind"] == "accepted" and events[-1]["kind"] == "cancelled"
        assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
        everything = await svc.client.get("/api/v1/tasks", params={"limit": 100})
        assert [t["id"] for t in everything.json()] == ids
        assert everything.headers["x-total-count"] == "20"
        again = await svc.client.delete(f"/api/v1/tasks/{old}")
        assert again.status_code == 409 and "cancelled" in again.json()["detail"]
