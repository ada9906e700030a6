"""The simulated robot: limits, walls, camera, range fan, gripper, determinism."""

from __future__ import annotations

import math

import pytest

from app.robot.driver import (
    CAMERA,
    DRIVE,
    GRIPPER,
    CameraCommand,
    DriveCommand,
    DriverMode,
    GripperCommand,
    Observation,
    Pose,
    RobotDriver,
)
from app.robot.sim import SimConfig, SimDriver, measure_speedup
from app.robot.world import World, WorldObject

QUIET = SimConfig(seed=3, blob_size_noise=0.0, blob_bearing_noise_rad=0.0, range_noise_m=0.0)


def room(*walls: list[float], objects: tuple[WorldObject, ...] = ()) -> World:
    return World.build((20.0, 10.0), list(walls), objects)


def drive_for(sim: SimDriver, cmd: DriveCommand, t0: float, t1: float) -> Observation:
    obs = sim.advance(t0)
    t = t0
    while t < t1 - 1e-9:
        sim.apply({DRIVE: cmd})
        t = round(t + 0.05, 6)
        obs = sim.advance(t)
    return obs


def test_sim_driver_satisfies_the_protocol() -> None:
    sim = SimDriver(room())
    assert isinstance(sim, RobotDriver)
    assert sim.resources == {"drive", "camera", "gripper"}


def test_drives_straight_at_the_commanded_speed_after_ramping() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    obs = drive_for(sim, DriveCommand(0.8, 0.0), 0.0, 5.0)
    assert obs.linear_mps == pytest.approx(0.8, abs=1e-6)
    # 0.8 s ramp at 1 m/s^2 covers 0.32 m, then 4.2 s at 0.8 m/s
    assert obs.pose.x_m == pytest.approx(2.0 + 0.32 + 0.8 * 4.2, abs=0.02)
    assert obs.pose.y_m == pytest.approx(5.0, abs=1e-6)


def test_speed_is_capped_at_the_limit() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    obs = drive_for(sim, DriveCommand(5.0, 9.0), 0.0, 3.0)
    assert obs.linear_mps == pytest.approx(1.0, abs=1e-3)  # along the mid-step heading
    assert obs.angular_radps == pytest.approx(1.5, abs=1e-6)


def test_acceleration_is_limited() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    obs = drive_for(sim, DriveCommand(1.0, 0.0), 0.0, 0.3)
    assert obs.linear_mps == pytest.approx(0.3, abs=0.011)


async def test_stop_zeroes_velocity_at_once() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    drive_for(sim, DriveCommand(1.0, 0.0), 0.0, 2.0)
    await sim.stop()
    x = sim.pose.x_m
    obs = await sim.read(2.5)
    assert obs.linear_mps == 0.0
    assert obs.pose.x_m == pytest.approx(x, abs=1e-9)


def test_missing_drive_command_decelerates_to_a_stop() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    drive_for(sim, DriveCommand(1.0, 0.0), 0.0, 2.0)
    sim.apply({DRIVE: None})
    obs = sim.advance(3.0)
    assert obs.linear_mps == pytest.approx(0.0, abs=1e-9)


def test_cannot_pass_through_a_wall() -> None:
    sim = SimDriver(room([6.0, 0.0, 6.0, 10.0]), Pose(4.0, 5.0, 0.0), QUIET)
    obs = drive_for(sim, DriveCommand(1.0, 0.0), 0.0, 8.0)
    assert obs.pose.x_m < 6.0 - 0.3 + 0.01
    assert obs.pose.x_m > 5.5  # it got to the wall
    assert obs.linear_mps == pytest.approx(0.0, abs=0.05)
    assert obs.status["collisions"] >= 1
    assert obs.ranges.min_range(0.3) == pytest.approx(0.3, abs=0.05)


def test_fault_holds_the_base_still() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    sim.inject_fault("motor overcurrent")
    obs = drive_for(sim, DriveCommand(1.0, 0.0), 0.0, 1.0)
    assert obs.mode is DriverMode.FAULT and obs.fault == "motor overcurrent"
    assert obs.pose.x_m == pytest.approx(2.0)
    sim.clear_fault()
    assert drive_for(sim, DriveCommand(1.0, 0.0), 1.0, 2.0).pose.x_m > 2.2


def test_range_fan_sees_the_wall_ahead() -> None:
    sim = SimDriver(room([6.0, 0.0, 6.0, 10.0]), Pose(3.0, 5.0, 0.0), QUIET)
    obs = sim.advance(0.0)
    ahead = min(obs.ranges.ranges_m[i] for i, a in enumerate(obs.ranges.angles_rad) if abs(a) < 0.2)
    assert ahead == pytest.approx(3.0 - 0.02, abs=0.05)  # to the wall's surface
    assert len(obs.ranges.ranges_m) == 24
    assert max(obs.ranges.ranges_m) <= 5.0


CUP = WorldObject("cup", "green", (8.0, 5.0))


def test_blob_visible_ahead_and_not_outside_the_field_of_view() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(4.0, 5.0, 0.0), QUIET)
    obs = sim.advance(0.0)
    blob = obs.blobs[0]
    assert blob.color == "green" and blob.object == "cup"
    assert blob.bearing_rad == pytest.approx(0.0, abs=1e-9)
    assert blob.image_x == pytest.approx(0.0, abs=1e-9)
    assert blob.distance_m == pytest.approx(4.0)
    turned = SimDriver(room(objects=(CUP,)), Pose(4.0, 5.0, math.radians(40.0)), QUIET)
    assert turned.advance(0.0).blobs == ()  # 40 deg off axis, the half FOV is 30


def test_blob_to_the_left_has_positive_bearing_and_negative_image_x() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(4.0, 5.0, math.radians(-20.0)), QUIET)
    blob = sim.advance(0.0).blobs[0]
    assert blob.bearing_rad == pytest.approx(math.radians(20.0))
    assert blob.image_x == pytest.approx(-20.0 / 30.0)


def test_blob_hidden_behind_a_wall() -> None:
    sim = SimDriver(room([6.0, 3.0, 6.0, 7.0], objects=(CUP,)), Pose(4.0, 5.0, 0.0), QUIET)
    assert sim.advance(0.0).blobs == ()


def test_blob_grows_as_the_robot_nears() -> None:
    far = SimDriver(room(objects=(CUP,)), Pose(2.0, 5.0, 0.0), QUIET).advance(0.0).blobs[0]
    near = SimDriver(room(objects=(CUP,)), Pose(6.0, 5.0, 0.0), QUIET).advance(0.0).blobs[0]
    assert near.size > far.size * 8  # about 1/d^2: (6/2)^2 = 9
    assert 0.0 < far.size < near.size <= 1.0


def test_blob_noise_varies_size_and_bearing() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(4.0, 5.0, 0.0), SimConfig(seed=1))
    sizes = {sim.advance(0.05 * k).blobs[0].size for k in range(10)}
    assert len(sizes) == 10


def test_camera_pans_at_a_limited_rate_and_shifts_the_view() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(4.0, 5.0, math.radians(60.0)), QUIET)
    assert sim.advance(0.0).blobs == ()  # 60 deg to the right, the half FOV is 30
    sim.apply({CAMERA: CameraCommand(math.radians(-60.0))})
    assert sim.advance(0.2).blobs == ()  # panned 18 deg: still 42 deg off axis
    half = sim.advance(0.5)
    assert half.camera_pan_rad == pytest.approx(math.radians(-45.0), abs=1e-6)  # 90 deg/s
    assert half.blobs[0].image_x == pytest.approx(0.5)  # 15 deg right of the image centre
    full = sim.advance(1.0)
    assert full.camera_pan_rad == pytest.approx(math.radians(-60.0), abs=1e-6)
    blob = full.blobs[0]
    assert blob.bearing_rad == pytest.approx(math.radians(-60.0))  # relative to the heading
    assert blob.image_x == pytest.approx(0.0, abs=1e-6)  # centred in the image


def test_gripper_grips_within_reach_and_releases_at_the_robot() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(7.5, 5.0, 0.0), QUIET)
    sim.advance(0.0)
    sim.apply({GRIPPER: GripperCommand("grip", "cup")})
    obs = sim.advance(0.05)
    assert obs.holding == "cup" and obs.blobs == ()
    assert sim.world_state()["holding"] == "cup"
    obs = drive_for(sim, DriveCommand(1.0, 0.0), 0.05, 3.0)
    sim.apply({GRIPPER: GripperCommand("release")})
    assert sim.holding is None
    x, y = sim.world_state()["objects"][0]["position"]
    assert (x, y) == pytest.approx((sim.pose.x_m, sim.pose.y_m))
    assert x > 9.5


def test_gripper_cannot_reach_far_objects() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(6.0, 5.0, 0.0), QUIET)
    sim.apply({GRIPPER: GripperCommand("grip", "cup")})
    assert sim.holding is None and sim.gripper_result == "out of reach"


def test_starts_holding_from_config() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(2.0, 5.0, 0.0), QUIET, holding="cup")
    assert sim.advance(0.0).holding == "cup"
    with pytest.raises(ValueError, match="holding"):
        SimDriver(room(objects=(CUP,)), holding="nope")


def test_trail_is_bounded() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), SimConfig(trail_length=10))
    drive_for(sim, DriveCommand(0.5, 0.2), 0.0, 10.0)
    assert len(sim.trail) == 10


def test_same_seed_same_run() -> None:
    def run(seed: int) -> list[tuple[float, ...]]:
        sim = SimDriver(room(objects=(CUP,)), Pose(2.0, 5.0, 0.0), SimConfig(seed=seed))
        out = []
        for k in range(40):
            obs = sim.advance(0.05 * k)
            sim.apply({DRIVE: DriveCommand(0.7, 0.3 * math.sin(k)), CAMERA: CameraCommand(0.2)})
            out.append((obs.pose.x_m, obs.pose.y_m, *(b.size for b in obs.blobs)))
        return out

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_bad_commands_stop_instead_of_crashing() -> None:
    sim = SimDriver(room(), Pose(2.0, 5.0, 0.0), QUIET)
    drive_for(sim, DriveCommand(1.0, 0.0), 0.0, 1.0)
    sim.apply({DRIVE: DriveCommand(math.nan, 0.0)})
    assert sim.bad_commands == 1
    assert sim.advance(2.0).linear_mps == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="pose"):
        SimDriver(room(), Pose(30.0, 5.0, 0.0))


def test_measure_speedup_reports_a_number() -> None:
    assert measure_speedup(2.0) > 1.0


def test_sim_follows_the_pure_kinematics_in_open_space() -> None:
    from app.robot.kinematics import BaseState, step

    cfg = QUIET
    sim = SimDriver(room(), Pose(5.0, 5.0, 0.0), cfg)
    sim.advance(0.0)
    sim.apply({DRIVE: DriveCommand(0.8, 0.6)})
    obs = sim.advance(3.0)
    state = BaseState(5.0, 5.0, 0.0)
    for _ in range(300):
        state = step(state, 0.8, 0.6, cfg.limits, cfg.physics_dt_s)
    assert obs.pose.x_m == pytest.approx(state.x_m, abs=0.02)
    assert obs.pose.y_m == pytest.approx(state.y_m, abs=0.02)
    assert obs.pose.heading_rad == pytest.approx(state.heading_rad, abs=0.02)


async def test_async_read_and_write_wrap_the_fast_path() -> None:
    sim = SimDriver(room(objects=(CUP,)), Pose(7.6, 5.0, 0.0), QUIET)
    await sim.start()
    await sim.read(0.0)
    await sim.write({GRIPPER: GripperCommand("grip")}, 0.0)  # nearest object in reach
    obs = await sim.read(0.1)
    assert obs.holding == "cup" and obs.status["gripper"] == "gripped"
    state = sim.world_state()
    assert state["objects"] == [
        {
            "name": "cup",
            "color": "green",
            "position": [pytest.approx(7.6), pytest.approx(5.0)],
            "known": False,
            "portable": True,
            "held": True,
        }
    ]
    await sim.close()
    assert (await sim.read(0.2)).mode is DriverMode.STOPPED
    assert sim.info()["name"] == "sim"


def test_fixed_objects_cannot_be_gripped() -> None:
    post = WorldObject("post", "red", (7.8, 5.0), portable=False)
    sim = SimDriver(room(objects=(post,)), Pose(7.5, 5.0, 0.0), QUIET)
    sim.apply({GRIPPER: GripperCommand("grip", "post")})
    assert sim.holding is None and sim.gripper_result == "not portable"


def test_time_advances_in_whole_fixed_steps() -> None:
    sim = SimDriver(room(), Pose(5.0, 5.0, 0.0), QUIET)
    sim.advance(10.0)
    sim.advance(10.037)
    assert sim.t_s == pytest.approx(10.03)
    sim.advance(10.04)
    assert sim.t_s == pytest.approx(10.04)
    assert sim.info()["steps"] == 4


def test_vectorised_rays_agree_with_pymunk_queries() -> None:
    from app.robot.sim.physics import Physics
    from app.robot.sim.rays import WallRays
    from app.robot.world import default_world

    world = default_world()
    physics = Physics(world.all_walls(), 6.0, 7.0, 0.0, 0.3)
    rays = WallRays(world.all_walls())
    angles = [k * 2 * math.pi / 36 for k in range(36)]
    cast = rays.cast(6.0, 7.0, angles, 5.0)
    for a, r in zip(angles, cast, strict=True):
        frac = physics.ray_fraction(6.0, 7.0, 6.0 + 5 * math.cos(a), 7.0 + 5 * math.sin(a))
        expected = 5.0 if frac is None else 5.0 * frac
        assert r == pytest.approx(expected, abs=0.01), a


def test_random_driving_never_goes_through_a_wall() -> None:
    import numpy as np

    from app.robot.world import default_world

    world = default_world()
    sim = SimDriver(world, Pose(2.0, 2.0, 0.0), SimConfig(seed=9))
    rng = np.random.default_rng(9)
    closest = math.inf
    for k in range(2400):  # two simulated minutes of erratic commands
        obs = sim.advance(0.05 * k)
        closest = min(closest, world.clearance(obs.pose.x_m, obs.pose.y_m))
        if k % 10 == 0:
            cmd = DriveCommand(float(rng.uniform(-0.5, 1.0)), float(rng.uniform(-1.5, 1.5)))
        sim.apply({DRIVE: cmd})
    assert sim.info()["collisions"] > 0  # it did hit walls ...
    assert closest >= 0.3 + 0.02 - 0.03  # ... and never sank into one
    assert world.contains(sim.pose.x_m, sim.pose.y_m)
