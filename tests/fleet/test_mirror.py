"""The fleet service re-plans with the benchmark's own step: on a scripted fleet (robots'
heartbeats and the ledger, no NATS) the service's moves are exactly the ones
:func:`app.fleet.allocation.replan` makes on the same plans with the settings
``abbra bench fleet --reading online --policy abbra-fleet`` uses."""

from __future__ import annotations

import math
import random
from datetime import UTC, datetime, timedelta

from app.bench.fleet import make_policy
from app.fleet.allocation import RobotPlan, Task, replan
from app.fleet.mirror import IN_FLIGHT, Move, mirror
from app.fleet.records import FleetTask
from app.fleet.replanner import Replanner
from app.fleet.robots import RobotEntry
from app.fleet.routes import euclidean
from app.fleet.schemas import Heartbeat, PlannedTask, Point, Pose, TaskOrder, Velocity

NOW = datetime(2026, 12, 18, 12, 0, tzinfo=UTC)
DRIVE_MPS = 2.0


def at(s: float) -> datetime:
    return NOW + timedelta(seconds=s)


def fleet_task(tid: str, point: tuple[float, float], robot: str, deadline_s: float | None = None,
               status: str = "queued", pinned: bool = False) -> FleetTask:  # fmt: skip
    order = TaskOrder(
        id=tid, kind="goto", label=tid, target=Point(x=point[0], y=point[1]),
        deadline_at=None if deadline_s is None else at(deadline_s),
    )  # fmt: skip
    return FleetTask(order, 0, NOW, status=status, robot=robot, attempt=2, acked=True,
                     pinned=pinned)  # fmt: skip


def entry(rid: str, pose: tuple[float, float], plan: list[FleetTask], active_eta_s: float = 0.0,
          mode: str = "running") -> RobotEntry:  # fmt: skip
    planned = [
        PlannedTask(id=t.id, attempt=t.attempt, status=t.status,  # type: ignore[arg-type]
                    eta_at=at(active_eta_s) if t.status == "active" else None)
        for t in plan
    ]  # fmt: skip
    hb = Heartbeat(
        robot_id=rid, boot="b", seq=1, sent_at=NOW, mode=mode,  # type: ignore[arg-type]
        pose=Pose(x=pose[0], y=pose[1], heading=0.0), velocity=Velocity(linear=0, angular=0),
        plan=planned, drive_mps=DRIVE_MPS,
    )  # fmt: skip
    return RobotEntry(rid, hb, 0.0)


def scripted(seed: int) -> tuple[list[RobotEntry], list[FleetTask], dict[str, RobotPlan],
                                 dict[str, Task]]:  # fmt: skip
    """Four robots holding 14 tasks dealt out badly (round robin), robot r0 busy with one;
    and the same fleet as the benchmark's robots would hold it."""
    rng = random.Random(seed)
    travel = euclidean(DRIVE_MPS)
    poses = {f"r{k}": (rng.uniform(0, 40), rng.uniform(0, 40)) for k in range(4)}
    dealt: dict[str, list[FleetTask]] = {rid: [] for rid in poses}
    tasks: dict[str, Task] = {}
    for k in range(14):
        rid = f"r{k % 4}"
        point = (rng.uniform(0, 40), rng.uniform(0, 40))
        deadline = None if k % 3 else 400.0
        status = "active" if k == 0 else "queued"
        dealt[rid].append(fleet_task(f"t{k}", point, rid, deadline, status))
        tasks[f"t{k}"] = Task(f"t{k}", point, math.inf if deadline is None else deadline)
    active_eta = round(travel(poses["r0"], tasks["t0"].point), 6)  # (datetimes: to the µs)
    entries = [entry(rid, poses[rid], dealt[rid], active_eta) for rid in poses]
    plans = {rid: RobotPlan(rid, poses[rid], 0.0, tuple(t.id for t in dealt[rid])) for rid in poses}
    plans["r0"] = RobotPlan("r0", tasks["t0"].point, active_eta, plans["r0"].stops[1:])
    return entries, [t for ts in dealt.values() for t in ts], plans, tasks


async def test_the_service_moves_what_the_benchmarks_replan_moves() -> None:
    bench = make_policy("abbra-fleet", "online", None, 0)
    replanner = Replanner()
    assert replanner.settings is getattr(bench, "settings")  # noqa: B009 - the one object
    try:
        for seed in range(3):
            entries, ledger, plans, tasks = scripted(seed)
            want, _ = replan(plans, tasks, 0.0, euclidean(DRIVE_MPS), batch=1,
                             settings=replanner.settings, seed=replanner.runs + 1)  # fmt: skip
            expected = sorted(
                Move(t, 2, next(r for r, p in plans.items() if t in p.stops), rid)
                for rid, p in want.items() for t in p.stops if t not in plans[rid].stops
            )  # fmt: skip
            assert len(expected) >= 2  # the dealt-out plans are bad: replan moves several tasks
            replanner.requested(1, 0.0)
            job = replanner.job(entries, ledger, NOW, 0.0)
            assert job is not None and job.batch == 1
            assert job.mirror.plans == plans and job.mirror.tasks == tasks
            assert sorted(await replanner.run(job)) == expected
            assert all(m.task != "t0" for m in expected)  # the started task is not a stop
    finally:
        replanner.close()  # its worker process


def test_a_robot_whose_heartbeat_lags_the_ledger_is_waited_for_then_left_out() -> None:
    a_task = fleet_task("x", (1.0, 0.0), "a")
    b_new = fleet_task("y", (5.0, 0.0), "b")
    b_new.acked = False  # just awarded: b's heartbeat does not list it yet
    a, b = entry("a", (0.0, 0.0), [a_task]), entry("b", (9.0, 0.0), [])
    silent = entry("c", (5.0, 5.0), [])  # agrees with the ledger, but heard 2 s ago
    a.seen_mono = b.seen_mono = 11.0
    silent.seen_mono = 9.5
    m = mirror([a, b], [a_task, b_new], NOW)
    assert m.in_flight == {"b"} and m.unsettled["b"] == IN_FLIGHT and list(m.plans) == ["a"]
    replanner = Replanner(wait_s=1.0)
    replanner.requested(1, 10.0)
    assert replanner.job([a, b, silent], [a_task, b_new], NOW, 10.5) is None  # waits
    job = replanner.job([a, b, silent], [a_task, b_new], NOW, 11.5)  # then goes on without b
    assert job is not None and list(job.mirror.plans) == ["a"]


def test_stopped_pinned_or_placeless_robots_are_left_out_and_late_tasks_wait() -> None:
    pinned = fleet_task("p", (1.0, 0.0), "a", pinned=True)
    lost = fleet_task("g", (-100.0, 0.0), "b", deadline_s=1.0)  # nobody makes this one
    late = fleet_task("l", (100.0, 0.0), "b", deadline_s=60.0)  # 50 s away at 2 m/s
    ok = fleet_task("o", (0.0, 5.0), "c")
    entries = [
        entry("a", (0.0, 0.0), [pinned]),
        entry("b", (0.0, 0.0), [lost, late]),  # g first: l arrives at 150 s, late
        entry("c", (0.0, 0.0), [ok]),
        entry("d", (0.0, 0.0), [], mode="estopped"),
    ]
    m = mirror(entries, [pinned, late, lost, ok], NOW)
    assert set(m.unsettled) == {"a", "d"} and not m.in_flight
    assert m.plans["b"].stops == () and m.unplaced == ["l"]  # g is out of reach: left alone
    assert m.holder == {"l": ("b", 2), "o": ("c", 2)}
    moves = m.replan(1)
    assert ("l", "b") in [(mv.task, mv.source) for mv in moves]  # the waiting one is placed
    assert all(mv.target in m.plans and mv.task in m.holder for mv in moves)
