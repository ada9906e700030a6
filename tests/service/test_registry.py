"""The task registry keeps finished tasks packed: same answers, no work for the collector."""

from __future__ import annotations

import gc

from app.runtime.registry import TaskRecord, TaskRegistry
from tests.service.conftest import Service


async def test_a_finished_task_reads_back_exactly_as_it_was(svc: Service) -> None:
    created = await svc.post({"kind": "goto", "target": {"x": 4, "y": 2}, "deadline_s": 60})
    task_id = created.json()["id"]
    await svc.cycles(3)
    live = svc.runtime.tasks.get(task_id)
    assert live is not None and not live.finished
    cancelled = (await svc.client.delete(f"/api/v1/tasks/{task_id}")).json()
    now = svc.runtime.now
    again = svc.runtime.tasks.get(task_id)
    assert again is not None and again is not live  # rebuilt from its packed form
    assert again.public(now) == cancelled
    events = (await svc.client.get(f"/api/v1/tasks/{task_id}/events")).json()
    assert events[0]["kind"] == "accepted" and events[-1]["kind"] == "cancelled"
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    page, total = svc.runtime.tasks.page(frozenset({"cancelled"}), 10, 0)
    assert total == 1 and page[0].public(now) == cancelled


async def test_finished_tasks_are_not_tracked_by_the_garbage_collector(svc: Service) -> None:
    ids = [
        (await svc.post({"kind": "goto", "target": {"x": 4, "y": 2}})).json()["id"]
        for _ in range(20)
    ]
    await svc.cycles(1)
    for task_id in ids[:15]:
        await svc.client.delete(f"/api/v1/tasks/{task_id}")
    gc.collect()
    registry: TaskRegistry = svc.runtime.tasks
    kept = [registry._records[i] for i in ids]
    assert not any(gc.is_tracked(k) for k in kept[:15])
    assert all(isinstance(k, TaskRecord) for k in kept[15:])
    assert registry.active_count == 5 and len(registry.unfinished()) == 5
    assert [r.id for r in registry.recent(3)] == ids[12:]
