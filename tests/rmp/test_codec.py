"""Codec vectors from the fact sheet: libsegwayrmp unit tests, worked checksums, a real trace."""

from __future__ import annotations

import math

import pytest

from app.robot.rmp import codec
from app.robot.rmp.codec import CanFrame
from app.robot.rmp.constants import (
    ConfigCommand,
    GainSchedule,
    OperationalMode,
    RmpModel,
    model_constants,
)

RMP200 = model_constants(RmpModel.RMP200)
RMP50 = model_constants(RmpModel.RMP50)


def frame(can_id: int, hexdata: str) -> CanFrame:
    return CanFrame(can_id, bytes.fromhex(hexdata))


def deg(rad: float) -> float:
    return math.degrees(rad)


# --- libsegwayrmp tests/segwayrmp_tests.cc (RMP200 constants) ---------------------------------
def test_lsr_attitude_vector_decodes_pitch_and_roll() -> None:
    s = codec.decode(frame(0x0401, "FFF9000FFFFF0009"), RMP200)
    assert isinstance(s, codec.Attitude)
    assert deg(s.pitch_rad) == pytest.approx(-0.897, abs=1e-3)
    assert deg(s.pitch_rate_radps) == pytest.approx(1.923, abs=1e-3)
    assert deg(s.roll_rad) == pytest.approx(-0.128, abs=1e-3)
    assert deg(s.roll_rate_radps) == pytest.approx(1.154, abs=1e-3)


def test_lsr_wheel_rates_vector_decodes_velocities_yaw_rate_and_frames() -> None:
    s = codec.decode(frame(0x0402, "000CFFF2004B18D4"), RMP200)
    assert isinstance(s, codec.WheelRates)
    assert s.left_mps == pytest.approx(0.0361, abs=1e-4)
    assert s.right_mps == pytest.approx(-0.0422, abs=1e-4)
    assert deg(s.yaw_rate_cw_radps) == pytest.approx(9.6154, abs=1e-4)
    assert s.servo_time_s == pytest.approx(63.56)


def test_lsr_wheel_displacement_vector_confirms_low_word_first() -> None:
    s = codec.decode(frame(0x0403, "FE06FFFF004F0000"), RMP200)
    assert isinstance(s, codec.WheelDisplacement)
    assert (s.left_counts, s.right_counts) == (-506, 79)
    assert s.left_m == pytest.approx(-0.0152341, abs=1e-7)
    assert s.right_m == pytest.approx(0.0023784, abs=1e-7)


def test_lsr_body_displacement_vector_decodes_fore_aft_and_yaw() -> None:
    s = codec.decode(frame(0x0404, "FC19FFFFFFACFFFF"), RMP200)
    assert isinstance(s, codec.BodyDisplacement)
    assert (s.fore_aft_counts, s.yaw_counts) == (-999, -84)
    assert s.fore_aft_m == pytest.approx(-0.0300768, abs=1e-7)
    assert deg(s.yaw_rad) == pytest.approx(-0.268452, abs=1e-5)  # LSR computes in float32


def test_lsr_torque_vector_decodes_newton_metres() -> None:
    s = codec.decode(frame(0x0405, "FFF900A700800000"), RMP200)
    assert isinstance(s, codec.MotorTorque)
    assert s.left_nm == pytest.approx(-0.006399, abs=1e-6)
    assert s.right_nm == pytest.approx(0.152651, abs=1e-6)


def test_lsr_power_vector_decodes_batteries() -> None:
    s = codec.decode(frame(0x0406, "00010000027A0138"), RMP200)
    assert isinstance(s, codec.PowerStatus)
    assert s.mode == OperationalMode.TRACTOR and s.mode_name == "tractor"
    assert s.ui_battery_v == pytest.approx(9.325)
    assert s.base_battery_v == pytest.approx(78.0)


# --- real CAN trace (Orca CAN_Data_logged.txt, tractor mode, stationary) ---------------------
def test_trace_power_frame_is_tractor_mode_at_76_volts() -> None:
    s = codec.decode(frame(0x0406, "00010000018D0130"), RMP200)
    assert isinstance(s, codec.PowerStatus)
    assert (s.mode, s.gain_schedule) == (1, 0)
    assert s.ui_battery_v == pytest.approx(6.3625)
    assert s.base_battery_v == pytest.approx(76.0)


def test_trace_wheel_displacement_is_negative_on_both_wheels() -> None:
    s = codec.decode(frame(0x0403, "BF8FFFFF8F09FFFF"), RMP200)
    assert isinstance(s, codec.WheelDisplacement)
    assert (s.left_counts, s.right_counts) == (-16497, -28919)
    assert s.left_m == pytest.approx(-0.497, abs=1e-3)
    assert s.right_m == pytest.approx(-0.871, abs=1e-3)


def test_trace_body_displacement_is_568_mm_and_217_degrees() -> None:
    s = codec.decode(frame(0x0404, "49C20000099D0001"), RMP200)
    assert isinstance(s, codec.BodyDisplacement)
    assert (s.fore_aft_counts, s.yaw_counts) == (
        18882,
        67997,
    )  # the sheet says 68509: a typo, 217.3° needs 67997
    assert s.fore_aft_m == pytest.approx(0.568, abs=1e-3)
    assert deg(s.yaw_rad) == pytest.approx(217.3, abs=0.1)


def test_trace_wheel_rates_show_yaw_drift_and_servo_frames() -> None:
    s = codec.decode(frame(0x0402, "00000000FFE00212"), RMP200)
    assert isinstance(s, codec.WheelRates)
    assert s.linear_mps == 0.0
    assert deg(s.yaw_rate_cw_radps) == pytest.approx(-4.1, abs=0.01)
    assert s.servo_frames == 530


def test_trace_cu_status_has_motors_enabled_and_no_faults() -> None:
    s = codec.decode(frame(0x0680, "000500800000" + "3E57"), RMP200)
    assert isinstance(s, codec.CuStatus)
    assert s.controller_mode == 5
    assert s.motors_enabled
    assert s.faults == () and s.warnings == ()
    assert s.flags == ("motors_enabled",)


def test_trace_build_id_and_ignored_ids() -> None:
    s = codec.decode(frame(0x0400, "07F005040D350423"), RMP200)
    assert s == codec.BuildInfo(0x07F0)
    assert codec.decode(frame(0x0414, "AA40000000000000"), RMP200) is None
    assert codec.decode(frame(0x0688, "0001000000000000"), RMP200) is None


def test_trace_shutdown_from_ui_means_powered_off() -> None:
    s = codec.decode(frame(0x0412, "00000000018E0000"), RMP200)
    assert isinstance(s, codec.PoweredOff)


def test_cu_status_faults_name_estop_and_integrity_bits() -> None:
    s = codec.CuStatus(controller_mode=0, word1=0x0040 | 0x0080 | 0x4000, word2=0x0200)
    assert s.faults == ("system_integrity_fault", "estop_open_b")
    assert s.warnings == ("low_battery_hazard",)


def test_small_model_uses_its_own_scale_factors() -> None:
    s = codec.decode(frame(0x0402, "0191019100000000"), RMP50)  # 401 counts
    assert isinstance(s, codec.WheelRates)
    assert s.linear_mps == pytest.approx(1.0)


def test_command_echo_decodes_counts_and_normalised_turn() -> None:
    s = codec.decode(frame(0x0407, "0064FE0000000000"), RMP200)
    assert s == codec.CommandEcho(100, -512, 100 / 332, -0.5)


# --- encoding -------------------------------------------------------------------------------
def test_motion_command_layout_is_big_endian_slots() -> None:
    f = codec.encode_motion(100, -5)
    assert f.can_id == 0x0413
    assert f.data == bytes.fromhex("0064FFFB00000000")


@pytest.mark.parametrize(
    ("velocity", "turn", "expected"),
    [
        (5000, 0, (1176, 0)),
        (-5000, 3000, (-1176, 1024)),
        (12.6, -3000.0, (13, -1024)),
        (float("nan"), float("nan"), (0, 0)),
    ],
)
def test_motion_command_clamps_to_limits(
    velocity: float, turn: float, expected: tuple[int, int]
) -> None:
    f = codec.encode_motion(velocity, turn)
    v = int.from_bytes(f.data[0:2], "big", signed=True)
    t = int.from_bytes(f.data[2:4], "big", signed=True)
    assert (v, t) == expected


def test_config_commands_put_id_in_slot2_and_parameter_in_byte7() -> None:
    assert codec.set_scale(ConfigCommand.VELOCITY_SCALE, 1.0).data.hex() == "00000000000a0010"
    assert codec.set_scale(ConfigCommand.ACCELERATION_SCALE, 0.5).data[5:] == b"\x0b\x00\x08"
    assert codec.set_scale(ConfigCommand.TURN_SCALE, 0.99).data[5:] == b"\x0c\x00\x0f"
    assert codec.set_gain_schedule(GainSchedule.HEAVY).data[4:] == b"\x00\x0d\x00\x02"
    assert codec.set_current_limit(1.0).data[4:] == b"\x00\x0e\x01\x00"
    assert codec.set_balance_lockout(True).data[4:] == b"\x00\x0f\x00\x01"
    assert codec.set_operational_mode(OperationalMode.TRACTOR).data[4:] == b"\x00\x10\x00\x01"
    assert codec.reset_integrators().data == bytes.fromhex("000000000032000F")


def test_config_command_can_carry_current_motion() -> None:
    f = codec.encode_config(ConfigCommand.GAIN_SCHEDULE, 1, velocity_counts=50, turn_counts=-2)
    assert f.data == bytes.fromhex("0032FFFE000D0001")


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: codec.set_scale(ConfigCommand.VELOCITY_SCALE, 1.5), "scale"),
        (lambda: codec.set_scale(ConfigCommand.GAIN_SCHEDULE, 0.5), "command"),
        (lambda: codec.set_current_limit(-0.1), "current_limit"),
        (lambda: codec.set_operational_mode(OperationalMode.DISABLED), "mode"),
        (lambda: codec.reset_integrators(0x10), "mask"),
        (lambda: codec.encode_config(ConfigCommand.NONE, 70000), "parameter"),
    ],
)
def test_bad_config_parameters_are_refused_naming_the_field(build: object, field: str) -> None:
    with pytest.raises(ValueError, match=f"^{field}"):
        build()  # type: ignore[operator]


def test_shutdown_is_0412_with_zero_data() -> None:
    assert codec.shutdown() == CanFrame(0x0412, bytes(8))


# --- counters -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("before", "after", "delta"),
    [
        (0, 10, 10),
        (10, 0, -10),
        (0xFFFF_FFFF, 0, 1),
        (0xFFFF_FFF0, 0x0000_0010, 0x20),
        (0x0000_0010, 0xFFFF_FFF0, -0x20),
        (-1, 0, 1),
        (0x7FFF_FFFF, -0x8000_0000, 1),
    ],
)
def test_counter_delta_is_exact_across_the_wrap(before: int, after: int, delta: int) -> None:
    assert codec.counter_delta(before, after) == delta


def test_uint32_and_int32_read_low_word_first() -> None:
    assert codec.uint32(0xFE06, 0xFFFF) == 0xFFFF_FE06
    assert codec.int32(0xFFFF_FE06) == -506
    assert codec.int32(0x0001_099D) == 67997
