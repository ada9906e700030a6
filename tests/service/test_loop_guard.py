"""Requests and stream sends keep out of the control loop's quiet window before a wake-up."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace
from typing import Any

from app.api.guard import PER_REQUEST_S, LoopGuard
from app.tasks import TaskKind
from tests.service.conftest import Service


def guarded(svc: Service, calls: list[str]) -> tuple[LoopGuard, dict[str, Any]]:
    async def inner(scope: Any, receive: Any, send: Any) -> None:
        calls.append(scope["path"])

    app = SimpleNamespace(state=SimpleNamespace(runtime=svc.runtime))
    scope = {"type": "http", "path": "/api/v1/tasks", "app": app}
    return LoopGuard(inner, quiet_s=0.008), scope


async def nothing() -> Any:
    return {"type": "http.request", "body": b""}


async def ignore(message: Any) -> None:
    return None


async def held_until_the_cycle(
    svc: Service, guard: LoopGuard, scope: dict[str, Any], calls: list[str]
) -> None:
    """The request waits (however many turns the event loop takes), then runs after a cycle."""
    request = asyncio.create_task(guard(scope, nothing, ignore))
    for _ in range(10):
        await asyncio.sleep(0)
    assert calls == [] and not request.done()
    await svc.cycles(1)
    await asyncio.wait_for(request, timeout=5.0)
    assert calls == ["/api/v1/tasks"]


async def test_a_request_in_the_quiet_window_starts_right_after_the_cycle(svc: Service) -> None:
    calls: list[str] = []
    guard, scope = guarded(svc, calls)
    svc.runtime.next_wake_mono = svc.mono.t_s + 0.004
    await held_until_the_cycle(svc, guard, scope, calls)


async def test_a_request_outside_the_window_or_with_the_loop_overdue_goes_at_once(
    svc: Service,
) -> None:
    calls: list[str] = []
    guard, scope = guarded(svc, calls)
    for wake_in_s in (0.030, -0.001):
        svc.runtime.next_wake_mono = svc.mono.t_s + wake_in_s
        await guard(scope, nothing, ignore)
    assert calls == ["/api/v1/tasks"] * 2


async def test_nothing_waits_while_the_loop_is_not_running_on_its_own(svc: Service) -> None:
    calls: list[str] = []
    guard, scope = guarded(svc, calls)
    assert svc.runtime.next_wake_mono is None
    await guard(scope, nothing, ignore)
    response = await svc.post({"kind": "goto", "target": {"x": 3, "y": 4}})
    assert calls == ["/api/v1/tasks"] and response.status_code == 201


async def test_the_window_is_at_most_a_quarter_of_a_tick(svc: Service) -> None:
    calls: list[str] = []
    guard, scope = guarded(svc, calls)
    guard.quiet_s = 1.0
    svc.runtime.next_wake_mono = svc.mono.t_s + 0.3 * svc.runtime.tick_s
    await guard(scope, nothing, ignore)
    assert calls == ["/api/v1/tasks"]


async def test_the_window_grows_with_the_requests_under_way(svc: Service) -> None:
    calls: list[str] = []
    guard, scope = guarded(svc, calls)
    tick_s = svc.runtime.tick_s
    assert guard.window_s(svc.runtime) == 0.008
    guard.under_way = 10
    assert guard.window_s(svc.runtime) == 0.008 + 10 * PER_REQUEST_S
    guard.under_way = 10_000
    assert guard.window_s(svc.runtime) == 0.25 * tick_s
    guard.under_way = 10
    svc.runtime.next_wake_mono = svc.mono.t_s + 0.009  # outside 8 ms, inside 8 + 3 ms
    await held_until_the_cycle(svc, guard, scope, calls)
    assert guard.under_way == 10


async def test_a_goal_without_a_path_field_is_planned_first_where_the_loop_has_room(
    svc: Service,
) -> None:
    gate = asyncio.Event()
    waited: list[int] = []

    async def room() -> None:
        waited.append(1)
        await gate.wait()

    svc.runtime.desk.make_room = room
    library = svc.runtime.library
    goto = {"kind": "goto", "target": {"x": 3.5, "y": 4.5}}
    first = asyncio.create_task(svc.post(goto))
    for _ in range(20):
        await asyncio.sleep(0)
    assert waited == [1] and not first.done()
    assert library.unplanned(TaskKind.GOTO, (3.5, 4.5), None) == (3.5, 4.5)
    gate.set()
    assert (await asyncio.wait_for(first, timeout=5.0)).status_code == 201
    assert library.unplanned(TaskKind.GOTO, (3.5, 4.5), None) is None
    assert (await svc.post(goto)).status_code == 201
    assert waited == [1]  # the field is kept: the second request did not wait
