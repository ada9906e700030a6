"""The fleet service re-plans between requests over a real nats-server: a request after
which :func:`app.fleet.allocation.replan` gives an accepted task to another robot, and the
move is carried out (revoke, then the next attempt on the new robot): every task held by
exactly one robot, none lost, all completed."""

from __future__ import annotations

from app.fleet.records import FleetTask
from tests.fleet.conftest import until
from tests.fleet.rig import Fleet


def holders(f: Fleet, task: FleetTask) -> list[str]:
    """The robots that hold ``task`` (any attempt)."""
    return [rid for rid, robot in f.robots.items() if task.id in robot.open]


async def test_a_request_after_which_replanning_moves_an_accepted_task(fleet: Fleet) -> None:
    # a at 0 and b at 20 on a line, robots that move only when the test advances them.
    # t1 at 12 goes to b (8 m against 12). t2 at 30 goes to b too (18 m more, a: 30), and
    # then b drives 26 m where a and b together drive 22: re-planning gives t1 back to a
    a = await fleet.add_agent("a", (0.0, 0.0), run_hz=None)
    b = await fleet.add_agent("b", (20.0, 0.0), run_hz=None)
    svc = fleet.svc
    await until(lambda: len(svc.robots.alive()) == 2, what="two heartbeats")
    t1, _ = await svc.submit(fleet.order("t1", 12.0, 0.0), robot=None, key=None)
    assert t1.robot == "b"
    await until(lambda: t1.acked and svc.replanner.runs == 1, what="b has t1; a re-plan ran")
    assert svc.replanner.moved == 0 and t1.robot == "b"  # nothing to improve yet
    t2, _ = await svc.submit(fleet.order("t2", 30.0, 0.0), robot=None, key=None)
    assert t2.robot == "b"
    await until(lambda: t1.robot == "a", what="the re-plan gives t1 to a")
    moved = [e for e in t1.events if e["kind"] == "reassigned"]
    assert [(e["from"], e["to"], e["attempt"]) for e in moved] == [("b", "a", 2)]
    await until(lambda: holders(fleet, t1) == ["a"] and t1.acked, what="b revoked t1, a has it")
    assert a.open[t1.id].attempt == 2 and t2.robot == "b" and holders(fleet, t2) == ["b"]
    assert svc.replanner.moved == 1 and svc.replanner.runs == 2
    for robot in (a, b):
        robot.advance(100.0)
    await until(fleet.all_finished, what="both tasks done")
    for task, rid in ((t1, "a"), (t2, "b")):
        assert task.status == "completed" and task.robot == rid
        assert [e["kind"] for e in task.events].count("completed") == 1
    assert not a.open and not b.open
