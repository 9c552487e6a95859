"""xarm_driver mechanics without ROS (causeway_ros.xarm_driver_core): JTC semantics, step and joint
limits, gripper pulse mapping, and the SDK session (start-up order, fault stop, shutdown) against the
recording XArmAPI double."""

from __future__ import annotations

import json

import numpy as np
import pytest

from causeway_ros.xarm_api_double import RecordingXArmAPI
from causeway_ros.xarm_driver_core import (
    ARM_JOINTS,
    ArmServoStreamer,
    GripperCommander,
    JointLimits,
    SdkFault,
    TrajectoryChannel,
    TrajectoryRejected,
    XArmDriverConfig,
    XArmDriverCore,
    drive_joint_to_pulse,
    pulse_to_drive_joint,
)

LIMITS = JointLimits.from_config_files()
HOME = np.array([0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0])


# ------------------------------------------------------------------ gripper mapping


def test_gripper_mapping_open_850_closed_0_linear():
    assert drive_joint_to_pulse(0.0) == 850.0
    assert drive_joint_to_pulse(0.85) == 0.0
    assert drive_joint_to_pulse(0.425) == pytest.approx(425.0)
    assert drive_joint_to_pulse(-0.1) == 850.0 and drive_joint_to_pulse(1.0) == 0.0  # clipped to the stroke
    for rad in np.linspace(0.0, 0.85, 11):
        assert pulse_to_drive_joint(drive_joint_to_pulse(rad)) == pytest.approx(rad, abs=1e-9)
    assert pulse_to_drive_joint(-10.0) == 0.85  # the SDK reports down to -10 when fully closed
    with pytest.raises(ValueError, match="finite"):
        drive_joint_to_pulse(float("nan"))


# ------------------------------------------------------------------ JTC channel


def _channel(stale=5.0):
    return TrajectoryChannel(ARM_JOINTS, LIMITS.lower, LIMITS.upper, stale)


def test_channel_interpolates_linearly_from_start_by_time_from_receipt():
    ch = _channel()
    p1, p2 = HOME + 0.1, HOME + np.array([0.2, 0.0, -0.1, 0.3, 0.0, 0.1])
    ch.accept(ARM_JOINTS, [(p1, 0.5), (p2, 1.0)], now=10.0, start=HOME)
    np.testing.assert_allclose(ch.sample(10.0), HOME)
    np.testing.assert_allclose(ch.sample(10.25), 0.5 * (HOME + p1))
    np.testing.assert_allclose(ch.sample(10.5), p1)
    np.testing.assert_allclose(ch.sample(10.75), 0.5 * (p1 + p2))
    assert not ch.finished(10.9) and ch.finished(11.0)
    np.testing.assert_allclose(ch.sample(11.2), p2)  # holds the last point


def test_channel_reorders_joint_names_and_newer_replaces_older():
    ch = _channel()
    names = list(reversed(ARM_JOINTS))
    target = HOME + np.arange(6) * 0.01
    ch.accept(names, [(target[::-1], 1.0)], now=0.0, start=HOME)
    np.testing.assert_allclose(ch.sample(1.0), target)
    mid = ch.sample(0.4)
    ch.accept(ARM_JOINTS, [(HOME, 0.2)], now=0.4, start=mid)  # replaces: starts from the setpoint
    np.testing.assert_allclose(ch.sample(0.4), mid)
    np.testing.assert_allclose(ch.sample(0.6), HOME, atol=1e-12)


def test_channel_first_point_at_zero_is_the_setpoint_now():
    ch = _channel()
    ch.accept(ARM_JOINTS, [(HOME + 0.05, 0.0), (HOME + 0.1, 0.5)], now=0.0, start=HOME)
    np.testing.assert_allclose(ch.sample(0.0), HOME + 0.05)
    np.testing.assert_allclose(ch.sample(0.25), HOME + 0.075)


def test_channel_empty_trajectory_is_rejected_and_the_motion_continues():
    # Jazzy's JTC discards an empty trajectory: the arm goes on to the end of the last one.
    ch = _channel()
    ch.accept(ARM_JOINTS, [(HOME + 0.1, 1.0)], now=0.0, start=HOME)
    with pytest.raises(TrajectoryRejected, match="Empty trajectory received"):
        ch.accept(ARM_JOINTS, [], now=0.3, start=HOME)
    np.testing.assert_allclose(ch.sample(0.5), HOME + 0.05)
    np.testing.assert_allclose(ch.sample(1.0), HOME + 0.1)


def test_channel_hold_is_a_one_point_trajectory_at_the_measured_joints():
    from causeway_ros.ros_conversions import hold_trajectory

    ch = _channel()
    ch.accept(ARM_JOINTS, [(HOME + 0.4, 2.0)], now=0.0, start=HOME)
    measured = HOME + 0.09  # the arm lags its setpoint (HOME + 0.1 at t = 0.5)
    msg = hold_trajectory(measured, 0.1)
    assert len(msg.points) == 1 and list(msg.joint_names) == list(ARM_JOINTS)
    ch.accept(msg.joint_names, [(msg.points[0].positions, 0.1)], now=0.5, start=ch.sample(0.5))
    for t in (0.6, 1.0, 2.0, 3.0):  # stopped at the measured joints, not at the old goal
        np.testing.assert_allclose(ch.sample(t), measured, atol=1e-12)


def test_channel_header_stamp_sets_the_start():
    ch = _channel()
    ch.accept(ARM_JOINTS, [(HOME + 0.1, 0.5)], now=0.0, start=HOME, start_time=0.5)  # due at 1.0
    np.testing.assert_allclose(ch.sample(0.5), HOME + 0.05)  # from the setpoint at receipt
    assert not ch.finished(0.9) and ch.finished(1.0)
    # Stamped 1 s ago: point 1 was due at -0.5, point 2 is due at 0.5 -> half way between them now.
    ch.accept(ARM_JOINTS, [(HOME, 0.5), (HOME + 0.2, 1.5)], now=0.0, start=HOME + 0.3, start_time=-1.0)
    np.testing.assert_allclose(ch.sample(0.0), HOME + 0.1)
    with pytest.raises(TrajectoryRejected, match="ends in the past"):
        ch.accept(ARM_JOINTS, [(HOME, 0.5)], now=10.0, start=HOME, start_time=9.0)


def test_channel_goes_stale_without_new_trajectories():
    ch = _channel(stale=0.4)
    ch.accept(ARM_JOINTS, [(HOME + 0.1, 2.0)], now=0.0, start=HOME)
    assert ch.sample(0.39) is not None
    assert ch.sample(0.41) is None and ch.hold_reason == "stale_commands"


@pytest.mark.parametrize(
    "names, points, match",
    [
        (ARM_JOINTS[:5], [(HOME[:5], 1.0)], "don't match the controller joints"),  # partial: JTC's default
        ((*ARM_JOINTS[:5], "joint7"), [(HOME, 1.0)], "Incoming joint joint7"),
        ((*ARM_JOINTS[:5], "joint1"), [(HOME, 1.0)], "duplicate"),
        ((), [], "don't match"),
        (ARM_JOINTS, [(HOME[:5], 1.0)], r"joint_names \(6\) and positions \(5\)"),
        (ARM_JOINTS, [(HOME, 0.5), (HOME, 0.5)], "not strictly increasing"),
        (ARM_JOINTS, [(HOME, -0.1)], ">= 0"),
        (ARM_JOINTS, [(HOME, 1.0, [0.1] * 6)], "Velocity of last trajectory point is not zero"),
        (ARM_JOINTS, [(HOME, 1.0, [0.1] * 5)], r"velocities \(5\)"),
        (ARM_JOINTS, [(np.r_[np.nan, HOME[1:]], 1.0)], "non-finite"),
        (ARM_JOINTS, [(np.r_[HOME[0], 2.5, HOME[2:]], 1.0)], "joint2 = 2.5000 rad outside"),
    ],
)
def test_channel_rejects_bad_trajectories_and_the_motion_continues(names, points, match):
    ch = _channel()
    ch.accept(ARM_JOINTS, [(HOME + 0.1, 1.0)], now=0.0, start=HOME)
    with pytest.raises(TrajectoryRejected, match=match):
        ch.accept(names, points, now=0.1, start=HOME)
    np.testing.assert_allclose(ch.sample(0.2), HOME + 0.02)
    assert ch.hold_reason is None and ch.last_receipt == 0.0  # a rejected message refreshes nothing


def test_channel_accepts_zero_end_velocity_and_any_intermediate_velocity():
    ch = _channel()
    ch.accept(ARM_JOINTS, [(HOME + 0.05, 0.5, [0.1] * 6), (HOME + 0.1, 1.0, [0.0] * 6)], now=0.0, start=HOME)
    np.testing.assert_allclose(ch.sample(1.0), HOME + 0.1)


def test_limits_come_from_robot_and_safety_yaml():
    # robot.yaml joint2 in [-2.059, 2.0944], safety.yaml margin 0.02, velocity 1.0 rad/s
    assert LIMITS.lower[1] == pytest.approx(-2.059 + 0.02)
    assert LIMITS.upper[1] == pytest.approx(2.0944 - 0.02)
    assert LIMITS.max_velocity_rad_s == pytest.approx(1.0)


# ------------------------------------------------------------------ arm streamer


def test_streamer_limits_each_tick_and_keeps_direction():
    s = ArmServoStreamer(LIMITS, servo_rate_hz=100.0, stale_command_s=5.0, q_initial=HOME)
    delta = np.array([0.3, -0.15, 0.0, 0.06, 0.0, -0.3])
    s.on_trajectory(ARM_JOINTS, [(HOME + delta, 0.05)], now=0.0)  # 6 rad/s asked, 1 rad/s allowed
    targets = []
    for k in range(100):
        cmd = s.tick(0.01 * (k + 1))
        if cmd is None:
            break
        targets.append(cmd.target)
    targets = np.array(targets)
    steps = np.abs(np.diff(np.vstack([HOME, targets]), axis=0))
    assert steps.max() <= 0.01 + 1e-12
    assert len(targets) == 30  # 0.3 rad at 0.01 rad/tick, then idle (nothing new to stream)
    np.testing.assert_allclose(targets[-1], HOME + delta, atol=1e-12)
    direction = (targets - HOME) / np.linalg.norm(targets - HOME, axis=1, keepdims=True)
    np.testing.assert_allclose(direction, np.tile(delta / np.linalg.norm(delta), (30, 1)), atol=1e-9)
    assert s.tick(1.0) is None and s.channel.hold_reason == "idle"


def test_streamer_brings_a_setpoint_outside_the_margin_back_at_the_step_limit():
    start = HOME.copy()
    start[1] = LIMITS.upper[1] + 0.015  # inside the URDF range, outside the margin band
    s = ArmServoStreamer(LIMITS, 100.0, 5.0, start)
    s.on_trajectory(ARM_JOINTS, [(HOME, 1.0)], now=0.0)
    cmd = s.tick(0.0)
    assert abs(cmd.target[1] - start[1]) <= 0.01 + 1e-12 and cmd.limited


# ------------------------------------------------------------------ gripper commander


def test_gripper_commander_sends_on_change_only_and_holds_at_measured():
    g = GripperCommander(stale_command_s=5.0, deadband_pulse=5.0)
    g.on_trajectory(["drive_joint"], [([0.85], 1.0)], now=0.0, measured_drive_joint=0.0)
    sent = [g.tick(0.1 * k, measured_pulse=850.0) for k in range(12)]
    pulses = [p for p in sent if p is not None]
    assert pulses[0] == 850.0 and pulses[-1] == 0.0
    assert all(b < a for a, b in zip(pulses, pulses[1:]))  # closing: decreasing pulses
    assert sent[-1] is None  # finished, final target already sent
    g.on_trajectory(["drive_joint"], [([0.0], 1.0)], now=2.0, measured_drive_joint=None)
    g.tick(2.5, measured_pulse=30.0)
    with pytest.raises(TrajectoryRejected, match="Empty trajectory"):  # JTC discards it: no hold
        g.on_trajectory(["drive_joint"], [], now=2.6, measured_drive_joint=None)
    g.on_trajectory(["drive_joint"], [([pulse_to_drive_joint(300.0)], 0.1)], now=2.6, measured_drive_joint=None)
    assert g.tick(2.7, measured_pulse=300.0) == 300.0  # hold where the gripper is
    assert g.tick(2.8, measured_pulse=310.0) is None  # once


def test_gripper_commander_holds_at_measured_once_when_commands_go_stale():
    g = GripperCommander(stale_command_s=0.3, deadband_pulse=5.0)
    g.on_trajectory(["drive_joint"], [([0.85], 2.0)], now=0.0, measured_drive_joint=0.0)
    assert g.tick(0.1, measured_pulse=850.0) is not None
    assert g.tick(0.5, measured_pulse=700.0) == 700.0  # stale while closing: stop where it is
    assert g.tick(0.6, measured_pulse=690.0) is None


# ------------------------------------------------------------------ SDK session with the double


def _core(tmp_path, monkeypatch, **overrides):
    control = tmp_path / "control.json"
    monkeypatch.setenv("CAUSEWAY_XARM_DOUBLE_CONTROL", str(control))
    monkeypatch.delenv("CAUSEWAY_XARM_DOUBLE_LOG", raising=False)
    monkeypatch.delenv("CAUSEWAY_XARM_DOUBLE_INITIAL", raising=False)
    logs: list[tuple[str, str]] = []
    cfg = XArmDriverConfig(robot_ip="10.0.0.9", **overrides)
    core = XArmDriverCore(cfg, LIMITS, api_factory=RecordingXArmAPI, log=lambda lv, m: logs.append((lv, m)))
    return core, control, logs


def _methods(core):
    return [c["method"] for c in core.api.calls]


def _inject(control, data):
    control.write_text(json.dumps(data))


def test_startup_order_and_servo_calls_in_radians(tmp_path, monkeypatch):
    core, _, _ = _core(tmp_path, monkeypatch)
    core.start()
    m = _methods(core)
    order = ["clean_error", "clean_warn", "motion_enable", "set_mode", "set_state"]
    idx = [m.index(x) for x in order]
    assert idx == sorted(idx)
    calls = {c["method"]: c for c in core.api.calls}
    assert calls["motion_enable"]["kwargs"] == {"enable": True}
    assert calls["set_mode"]["args"] == [1] and calls["set_state"]["args"] == [0]
    assert core.api.calls[0]["args"] == ["10.0.0.9"] and core.api.calls[0]["kwargs"]["is_radian"] is True
    assert calls["set_gripper_mode"]["args"] == [0] and calls["set_gripper_enable"]["args"] == [True]
    t0 = core.clock()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.05, 0.1)], now=t0)
    for k in range(12):
        core.servo_tick(t0 + 0.01 * k)
    servo = [c for c in core.api.calls if c["method"] == "set_servo_angle_j"]
    assert len(servo) == 11 and all(c["kwargs"] == {"is_radian": True} and c["ret"] == 0 for c in servo)
    np.testing.assert_allclose(core.api.get_servo_angle(is_radian=True)[1][:6], HOME + 0.05, atol=1e-6)


def test_gripper_tick_uses_pulses_without_waiting_for_arm_motion(tmp_path, monkeypatch):
    core, _, _ = _core(tmp_path, monkeypatch)
    core.start()
    t0 = core.clock()
    core.on_gripper_trajectory(["drive_joint"], [([0.85], 0.2)], now=t0)
    for k in range(5):
        core.gripper_tick(t0 + 0.1 * k)
    sets = [c for c in core.api.calls if c["method"] == "set_gripper_position"]
    assert [c["args"][0] for c in sets] == [850.0, 425.0, 0.0]
    assert all(c["kwargs"]["wait"] is False and c["kwargs"]["wait_motion"] is False for c in sets)


@pytest.mark.parametrize(
    "control, cause",
    [
        ({"return_codes": {"set_servo_angle_j": 3}}, "set_servo_angle_j returned code 3"),
        ({"raise_on": "set_servo_angle_j"}, "set_servo_angle_j raised ConnectionError"),
        ({"error_code": 31}, "controller error_code 31"),
    ],
)
def test_sdk_error_stops_the_arm_with_state_4_and_no_more_targets(tmp_path, monkeypatch, control, cause):
    core, control_file, logs = _core(tmp_path, monkeypatch)
    core.start()
    t0 = core.clock()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.05, 1.0)], now=t0)
    for k in range(3):
        assert core.servo_tick(t0 + 0.01 * k) is not None
    _inject(control_file, control)
    for k in range(3, 10):
        core.read_joints()  # the double fires the error callback here, before the next servo call
        core.servo_tick(t0 + 0.01 * k)
    assert core.fault is not None and cause in core.fault.detail
    m = _methods(core)
    stop = len(m) - 1 - m[::-1].index("set_state")
    assert core.api.calls[stop]["args"] == [4]
    assert "set_servo_angle_j" not in [c["method"] for c in core.api.calls[stop:] if c["ret"] == 0]
    assert core.on_arm_trajectory(ARM_JOINTS, [(HOME, 1.0)]) == "ignored: faulted"
    assert any(lv == "error" and "set_state(4)" in msg for lv, msg in logs)


def test_controller_warning_alone_does_not_stop(tmp_path, monkeypatch):
    core, control_file, logs = _core(tmp_path, monkeypatch)
    core.start()
    t0 = core.clock()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.05, 1.0)], now=t0)
    _inject(control_file, {"warn_code": 10})
    for k in range(5):
        core.servo_tick(t0 + 0.01 * k)
    assert core.fault is None and core.servo_commands >= 4
    assert any(lv == "warn" and "warn_code 10" in msg for lv, msg in logs)


def test_start_fails_clearly_on_a_refused_enable(tmp_path, monkeypatch):
    core, control_file, _ = _core(tmp_path, monkeypatch)
    _inject(control_file, {"return_codes": {"motion_enable": 11}})
    with pytest.raises(SdkFault, match="motion_enable returned code 11"):
        core.start()


def test_shutdown_sets_mode_0_state_4_and_disconnects(tmp_path, monkeypatch):
    core, _, logs = _core(tmp_path, monkeypatch)
    core.start()
    core.shutdown()
    tail = [(c["method"], c["args"]) for c in core.api.calls[-4:]]
    assert tail == [("set_mode", [0]), ("set_state", [4]), ("release_error_warn_changed_callback", tail[2][1]),
                    ("disconnect", [])]
    assert not core.api.connected
    core.shutdown()  # idempotent
    assert [c["method"] for c in core.api.calls].count("disconnect") == 1


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"servo_rate_hz": 0}, "servo_rate_hz must be a finite number > 0"),
        ({"stale_command_s": float("nan")}, "stale_command_s"),
        ({"api_factory": "xarm.wrapper.XArmAPI"}, "module:Class"),
        ({"gripper_deadband_pulse": -1}, "gripper_deadband_pulse"),
    ],
)
def test_config_rejects_bad_values(overrides, match):
    with pytest.raises(ValueError, match=match):
        XArmDriverConfig(robot_ip="x", **overrides)
    with pytest.raises(ValueError, match="robot_ip"):
        XArmDriverConfig(robot_ip="")
