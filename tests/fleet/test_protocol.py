"""The fleet protocol end to end in one process: a real nats-server, the fleet service and
agents whose robots are in memory (:class:`~app.fleet.memrobot.MemoryRobot`)."""

from __future__ import annotations

import pytest

from app.fleet.natsserver import NatsServer
from app.fleet.schemas import TaskOrder
from app.runtime.errors import Rejected
from tests.fleet.conftest import until
from tests.fleet.rig import Fleet, start_service, stop_service


async def three_robots(f: Fleet) -> None:
    for rid, pose in (("a", (0.0, 0.0)), ("b", (10.0, 0.0)), ("c", (0.0, 10.0))):
        await f.add_agent(rid, pose)
    await until(lambda: len(f.svc.robots.alive()) == 3, what="three heartbeats")


async def test_each_task_goes_to_the_nearest_robot_and_is_completed(fleet: Fleet) -> None:
    await three_robots(fleet)
    spots = {"a": (1.0, 1.0), "b": (9.0, 1.0), "c": (1.0, 9.0)}
    tasks = {}
    for rid, (x, y) in spots.items():
        task, replayed = await fleet.svc.submit(fleet.order(rid, x, y, 60), robot=None, key=None)
        assert task.robot == rid and not replayed
        tasks[rid] = task
    await until(fleet.all_finished, what="every task finished")
    for rid, task in tasks.items():
        kinds = [e["kind"] for e in task.events]
        assert task.status == "completed" and task.robot == rid
        assert kinds[:3] == ["accepted", "assigned", "received"] and kinds[-1] == "completed"
        assert [e["seq"] for e in task.events] == list(range(1, len(kinds) + 1))


async def test_a_retried_request_with_its_key_is_the_same_task(fleet: Fleet) -> None:
    await three_robots(fleet)
    first, _ = await fleet.svc.submit(fleet.order("x", 1, 1), robot=None, key="k1")
    again, replayed = await fleet.svc.submit(fleet.order("x", 1, 1), robot=None, key="k1")
    assert replayed and again.id == first.id and len(fleet.svc.tasks) == 1


async def test_a_pinned_task_goes_to_its_robot_and_an_unknown_robot_is_refused(
    fleet: Fleet,
) -> None:
    await three_robots(fleet)
    task, _ = await fleet.svc.submit(fleet.order("far", 1, 1), robot="b", key=None)
    assert task.robot == "b" and task.pinned
    with pytest.raises(Rejected) as err:
        await fleet.svc.submit(fleet.order("x", 1, 1), robot="zed", key=None)
    assert err.value.field == "robot"


async def test_a_task_every_robot_refuses_is_a_422_naming_the_field(fleet: Fleet) -> None:
    await three_robots(fleet)
    order = TaskOrder(id="f1", kind="find", label="find", object="green")
    with pytest.raises(Rejected) as err:
        await fleet.svc.submit(order, robot=None, key=None)
    assert err.value.field == "kind"
    assert "f1" not in fleet.svc.tasks


@pytest.mark.slow
async def test_a_silent_robot_is_lost_and_its_tasks_are_completed_by_the_others(
    fleet: Fleet,
) -> None:
    await three_robots(fleet)
    await fleet.robots["a"].estop()  # it holds its tasks without doing them
    held = []
    for k in range(3):
        task, _ = await fleet.svc.submit(fleet.order(f"h{k}", 0.5 + k, 0.5), robot=None, key=None)
        assert task.robot == "a"
        held.append(task)
    await until(lambda: all(t.acked for t in held), what="robot a has its tasks")
    await fleet.kill_agent("a")
    took = await until(lambda: not fleet.svc.robots.robots["a"].alive, 5.0, "robot a lost")
    assert took > 1.0  # not before its heartbeat was 2 s old
    await until(fleet.all_finished, what="the others finish a's tasks")
    for task in held:
        moved = [e for e in task.events if e["kind"] == "reassigned"]
        assert task.status == "completed" and task.robot in ("b", "c")
        assert moved and moved[0]["from"] == "a" and moved[0]["to"] == task.robot
    assert fleet.svc.robots.robots["a"].public(fleet.svc.clock)["mode"] == "lost"


@pytest.mark.slow
async def test_an_agent_works_on_while_nats_is_away_and_catches_up(
    fleet: Fleet, nats_server: NatsServer
) -> None:
    await three_robots(fleet)
    robot = fleet.robots["b"]
    await robot.estop()
    task, _ = await fleet.svc.submit(fleet.order("t", 9.0, 3.0), robot="b", key=None)
    await until(lambda: task.acked, what="robot b has the task")
    nats_server.kill()
    await robot.release()
    agent = fleet.agents["b"][0]
    await until(lambda: not robot.open, what="b finishes with NATS away")
    await until(lambda: len(agent.outbox) > 0, what="its events held")
    port = nats_server.port
    nats_server.start()
    assert nats_server.port == port
    await until(lambda: task.status == "completed", 15.0, "the service hears of it")
    await until(lambda: len(fleet.svc.robots.alive()) == 3, 10.0, "everyone reconnected")
    assert not agent.outbox
    kinds = [e["kind"] for e in task.events]
    assert kinds.count("completed") == 1


@pytest.mark.slow
async def test_a_restarted_fleet_service_has_every_task_and_what_happened_meanwhile(
    fleet: Fleet,
) -> None:
    await three_robots(fleet)
    for rid in "abc":
        await fleet.robots[rid].estop()
    ids = []
    for k in range(6):
        task, _ = await fleet.svc.submit(fleet.order(f"t{k}", 1.0 + k, 2.0), robot=None, key=None)
        ids.append(task.id)
    await until(lambda: all(fleet.svc.tasks[i].acked for i in ids), what="all received")
    await stop_service(fleet.svc, fleet.runner)
    for rid in "abc":
        await fleet.robots[rid].release()
    await until(lambda: not any(r.open for r in fleet.robots.values()), what="robots done")
    fleet.svc, fleet.runner = await start_service(fleet.url, fleet.db)
    assert sorted(fleet.svc.tasks) == sorted(ids)
    await until(fleet.all_finished, 10.0, "the backlog of events replayed")
    assert all(fleet.svc.tasks[i].status == "completed" for i in ids)


async def test_estop_reaches_one_robot_or_all_and_release_lets_them_go(fleet: Fleet) -> None:
    await three_robots(fleet)
    await fleet.svc.stop("estop", "b")
    await until(lambda: fleet.robots["b"].estopped, what="b stopped")
    assert not fleet.robots["a"].estopped
    await fleet.svc.stop("estop", None)
    await until(lambda: all(r.estopped for r in fleet.robots.values()), what="all stopped")
    await until(
        lambda: all(e.hb.mode == "estopped" for e in fleet.svc.robots.alive()), what="reported"
    )
    await fleet.svc.stop("release", None)
    await until(lambda: not any(r.estopped for r in fleet.robots.values()), what="released")


@pytest.mark.slow
async def test_a_task_its_robot_predicts_to_miss_moves_to_one_that_can_make_it(
    fleet: Fleet,
) -> None:
    far = await fleet.add_agent("far", (0.0, 0.0))
    await until(lambda: len(fleet.svc.robots.alive()) == 1, what="one robot")
    busy, _ = await fleet.svc.submit(fleet.order("busy", 0.0, 200.0), robot=None, key=None)
    await until(lambda: busy.status == "active", what="far on its way to 'busy' (20 s)")
    late, _ = await fleet.svc.submit(fleet.order("late", 100.0, 0.0, 30.0), robot=None, key=None)
    assert busy.robot == "far" and late.robot == "far"
    await until(lambda: late.feasible is False, what="far predicts it will miss 'late'")
    assert far.open[late.id].status == "queued"
    await fleet.add_agent("near", (99.0, 0.0))
    await until(lambda: late.robot == "near", 10.0, "'late' moved to the robot near it")
    moved = [e for e in late.events if e["kind"] == "reassigned"]
    assert moved[-1]["from"] == "far" and moved[-1]["to"] == "near"
    await until(lambda: late.status == "completed", what="'late' done in time")
    await until(lambda: late.id not in far.open, what="far got the revoke")


@pytest.mark.slow
async def test_a_restarted_fleet_service_does_not_release_stopped_robots(fleet: Fleet) -> None:
    await three_robots(fleet)
    await fleet.svc.stop("estop", None)
    await until(lambda: all(r.estopped for r in fleet.robots.values()), what="all stopped")
    await stop_service(fleet.svc, fleet.runner)
    fleet.svc, fleet.runner = await start_service(fleet.url, fleet.db)
    await until(lambda: len(fleet.svc.robots.alive()) == 3, what="the new service hears them")
    first = {e.id: e.hb.seq for e in fleet.svc.robots.alive()}
    await until(
        lambda: all(e.hb.seq >= first[e.id] + 6 for e in fleet.svc.robots.alive()),
        what="six more heartbeats from each",
    )
    assert all(r.estopped for r in fleet.robots.values())
