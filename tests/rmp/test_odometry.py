"""Odometry from the integrated counters: scaling, midpoint heading, wrap, re-baselining."""

from __future__ import annotations

import math

import pytest

from app.robot.rmp.codec import BodyDisplacement, int32
from app.robot.rmp.constants import RmpModel, model_constants
from app.robot.rmp.odometry import Odometer, wrap_angle

M = model_constants(RmpModel.RMP200)


def body(fore: int, yaw: int) -> BodyDisplacement:
    fore, yaw = int32(fore), int32(yaw)
    return BodyDisplacement(fore, yaw, fore / M.counts_per_m, yaw / M.counts_per_rev * 2 * math.pi)


def test_first_reading_is_the_baseline_and_moves_nothing() -> None:
    odo = Odometer(M)
    odo.update(body(123456, 9999))
    assert (odo.pose.x_m, odo.pose.y_m, odo.pose.heading_rad) == (0.0, 0.0, 0.0)


def test_straight_drive_of_one_metre() -> None:
    odo = Odometer(M)
    for i in range(11):
        odo.update(body(round(i * M.counts_per_m / 10), 0))
    assert odo.pose.x_m == pytest.approx(1.0, abs=1e-4)
    assert odo.pose.y_m == pytest.approx(0.0)
    assert odo.distance_m == pytest.approx(1.0, abs=1e-4)


def test_forward_drive_across_the_32_bit_wrap_is_continuous() -> None:
    odo = Odometer(M)
    start = 0xFFFF_FFFF - 1000
    for i in range(21):
        odo.update(body((start + i * 200) & 0xFFFF_FFFF, 0))
    assert odo.pose.x_m == pytest.approx(4000 / M.counts_per_m)
    assert odo.jumps == 0


def test_reverse_drive_from_zero_wraps_backwards() -> None:
    odo = Odometer(M)
    for i in range(11):
        odo.update(body((-i * 300) & 0xFFFF_FFFF, 0))
    assert odo.pose.x_m == pytest.approx(-3000 / M.counts_per_m)


def test_quarter_circle_uses_the_midpoint_heading() -> None:
    odo = Odometer(M)
    radius_m, n = 1.0, 200
    arc_counts = math.pi / 2 * radius_m * M.counts_per_m
    yaw_counts = M.counts_per_rev / 4
    for i in range(n + 1):
        odo.update(body(round(arc_counts * i / n), round(yaw_counts * i / n)))
    assert odo.pose.x_m == pytest.approx(1.0, abs=2e-3)
    assert odo.pose.y_m == pytest.approx(1.0, abs=2e-3)
    assert odo.pose.heading_rad == pytest.approx(math.pi / 2, abs=1e-3)


def test_yaw_sign_flips_the_heading() -> None:
    odo = Odometer(M, yaw_sign=-1)
    odo.update(body(0, 0))
    odo.update(body(0, round(M.counts_per_rev / 8)))
    assert odo.pose.heading_rad == pytest.approx(-math.pi / 4, abs=1e-4)


def test_implausible_jump_rebaselines_and_is_counted() -> None:
    odo = Odometer(M)
    odo.update(body(500_000, 0))
    odo.update(body(0, 0))  # a late integrator reset: 15 m in one frame
    odo.update(body(3321, 0))
    assert odo.jumps == 1
    assert odo.pose.x_m == pytest.approx(3321 / M.counts_per_m)


def test_rebaseline_forgets_the_previous_reading() -> None:
    odo = Odometer(M)
    odo.update(body(0, 0))
    odo.rebaseline()
    odo.update(body(20000, 0))
    assert odo.pose.x_m == 0.0


def test_settling_readings_only_move_the_baseline() -> None:
    odo = Odometer(M)
    odo.update(body(100, 0), integrate=False)
    odo.update(body(200, 0), integrate=False)
    odo.update(body(300, 0))
    assert odo.pose.x_m == pytest.approx(100 / M.counts_per_m)


@pytest.mark.parametrize(
    ("angle", "folded"),
    [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi / 2, -math.pi / 2)],
)
def test_wrap_angle_folds_into_minus_pi_pi(angle: float, folded: float) -> None:
    assert wrap_angle(angle) == pytest.approx(folded)
