"""The emulator's behaviour on a simulated clock: status cycle, firmware timeout, config."""

from __future__ import annotations

import pytest

from app.robot.rmp import codec
from app.robot.rmp.constants import ConfigCommand, RmpModel, model_constants
from app.robot.rmp.emulator import EmulatorConfig, EmulatorCore

M = model_constants(RmpModel.RMP200)


def test_each_10ms_cycle_emits_the_nine_status_frames_of_the_trace_order() -> None:
    core = EmulatorCore(now_s=0.0)
    frames = core.advance(0.01)
    ids = [f.can_id for f in frames]
    assert ids == [0x0403, 0x0404, 0x0405, 0x0406, 0x0407, 0x0400, 0x0401, 0x0680, 0x0402]
    decoded = [codec.decode(f, M) for f in frames]
    power = next(s for s in decoded if isinstance(s, codec.PowerStatus))
    assert power.mode_name == "tractor" and power.base_battery_v == pytest.approx(76.0)
    cu = next(s for s in decoded if isinstance(s, codec.CuStatus))
    assert cu.motors_enabled and cu.faults == ()


def test_commanded_velocity_is_integrated_into_the_counters() -> None:
    core = EmulatorCore(EmulatorConfig(max_accel_mps2=0), now_s=0.0)
    t = 0.0
    for _ in range(10):  # 1 s of 0.5 m/s, a command every 100 ms
        core.receive(codec.encode_motion(0.5 * 332, 0), t)
        t += 0.1
        frames = core.advance(t)
    body = [codec.decode(f, M) for f in frames if f.can_id == 0x0404][-1]
    assert isinstance(body, codec.BodyDisplacement)
    assert body.fore_aft_m == pytest.approx(0.5, abs=0.01)
    assert core.x_m == pytest.approx(0.5, abs=0.01)


def test_wheels_stop_400ms_after_the_last_command() -> None:
    core = EmulatorCore(EmulatorConfig(max_accel_mps2=0), now_s=0.0)
    core.receive(codec.encode_motion(300, 0), 0.0)
    core.advance(0.39)
    assert core.linear_mps > 0.8
    assert core.motion_active(0.40)
    core.advance(0.42)
    assert not core.motion_active(0.42)
    assert core.linear_mps == 0.0


def test_positive_turn_command_turns_left() -> None:
    core = EmulatorCore(EmulatorConfig(max_angular_accel_radps2=0), now_s=0.0)
    core.receive(codec.encode_motion(0, 447), 0.0)
    frames = core.advance(0.2)
    assert core.heading_rad > 0.15
    rates = codec.decode(frames[-1], M)
    assert isinstance(rates, codec.WheelRates)
    assert rates.yaw_rate_cw_radps < 0  # the RMP reports clockwise-positive


def test_reset_integrators_zeroes_the_counters() -> None:
    core = EmulatorCore(EmulatorConfig(initial_counts=(1000, 2000, 3000, 4000)), now_s=0.0)
    core.receive(codec.reset_integrators(), 0.0)
    body = codec.decode(core.advance(0.01)[1], M)
    assert body == codec.BodyDisplacement(0, 0, 0.0, 0.0)


def test_failing_reset_keeps_the_counters_like_some_rmp50s() -> None:
    core = EmulatorCore(EmulatorConfig(initial_counts=(1000, 0, 0, 0), honour_reset=False))
    core.receive(codec.reset_integrators(), 0.0)
    body = codec.decode(core.advance(0.01)[1], M)
    assert isinstance(body, codec.BodyDisplacement) and body.fore_aft_counts == 1000


def test_scale_factor_commands_scale_the_motion() -> None:
    core = EmulatorCore(EmulatorConfig(max_accel_mps2=0), now_s=0.0)
    core.receive(codec.set_scale(ConfigCommand.VELOCITY_SCALE, 0.5), 0.0)
    core.receive(codec.encode_motion(332, 0), 0.0)
    core.advance(0.1)
    assert core.linear_mps == pytest.approx(0.5)


def test_shutdown_powers_off_and_the_ui_repeats_0412() -> None:
    core = EmulatorCore(now_s=0.0)
    core.receive(codec.encode_motion(300, 0), 0.0)
    core.receive(codec.shutdown(), 0.01)
    frames = core.advance(0.2)
    assert core.shutdowns == 1 and not core.powered and core.linear_mps == 0.0
    assert {f.can_id for f in frames} == {0x0412, 0x0414}
    assert isinstance(codec.decode(frames[0], M), codec.PoweredOff)


def test_a_command_after_shutdown_wakes_the_base() -> None:
    core = EmulatorCore(now_s=0.0)
    core.receive(codec.shutdown(), 0.0)
    core.advance(0.5)
    core.receive(codec.encode_motion(0, 0), 0.5)
    assert core.powered
    assert len(core.advance(0.51)) == 9


def test_paused_streaming_sends_nothing_but_still_integrates() -> None:
    core = EmulatorCore(EmulatorConfig(max_accel_mps2=0), now_s=0.0)
    core.streaming = False
    core.receive(codec.encode_motion(332, 0), 0.0)
    assert core.advance(0.2) == []
    assert core.x_m == pytest.approx(0.2, abs=0.011)


def test_firmware_timeout_is_recorded_400ms_after_the_last_command() -> None:
    core = EmulatorCore(now_s=0.0)
    for i in range(5):
        core.receive(codec.encode_motion(100, 0), i * 0.05)
        core.advance(i * 0.05)
    core.advance(1.0)
    [(last_s, stopped_s)] = core.timeouts
    assert last_s == pytest.approx(0.2)
    assert 0.4 < stopped_s - last_s <= 0.41 + 1e-9
