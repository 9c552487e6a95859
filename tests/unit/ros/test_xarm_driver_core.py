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
    # robot.yaml joint2 in [-2.059, 2.0944], safety.yaml margin 0.02, 1.0 rad/s, 10 rad/s^2, 100 rad/s^3
    assert LIMITS.lower[1] == pytest.approx(-2.059 + 0.02)
    assert LIMITS.upper[1] == pytest.approx(2.0944 - 0.02)
    assert LIMITS.max_velocity_rad_s == pytest.approx(1.0)
    assert LIMITS.max_acceleration_rad_s2 == pytest.approx(10.0) and LIMITS.max_jerk_rad_s3 == pytest.approx(100.0)


# ------------------------------------------------------------------ arm streamer (ruckig)


def _stream(s, t0, seconds, dt=0.01):
    out = []
    for k in range(int(round(seconds / dt))):
        cmd = s.tick(t0 + dt * (k + 1))
        out.append(None if cmd is None else cmd.target)
    return out


def _derivatives(targets, start, dt=0.01):
    q = np.vstack([start, start, start, np.array(targets)])  # at rest before the first target
    v = np.diff(q, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return v, a, j


def test_streamer_limits_velocity_acceleration_and_jerk_and_arrives():
    s = ArmServoStreamer(LIMITS, servo_rate_hz=100.0, stale_command_s=5.0, q_initial=HOME)
    delta = np.array([0.3, -0.15, 0.0, 0.06, 0.0, -0.3])
    s.on_trajectory(ARM_JOINTS, [(HOME + delta, 0.05)], now=0.0)  # 6 rad/s asked, 1 rad/s allowed
    out = _stream(s, 0.0, 2.0)
    targets = [q for q in out if q is not None]
    assert out[len(targets):] == [None] * (len(out) - len(targets))  # then idle: nothing new to stream
    v, a, j = _derivatives(targets, HOME)
    assert np.abs(v).max() <= LIMITS.max_velocity_rad_s + 1e-6
    assert np.abs(a).max() <= LIMITS.max_acceleration_rad_s2 + 1e-6
    assert np.abs(j).max() <= LIMITS.max_jerk_rad_s3 + 1e-6
    np.testing.assert_allclose(targets[-1], HOME + delta, atol=1e-9)
    # 0.3 rad under 1 rad/s, 10 rad/s^2, 100 rad/s^3 takes ~0.5 s, not the 0.05 s asked
    assert 0.4 < 0.01 * len(targets) < 0.7, len(targets)
    # all joints time-synchronised (ruckig): each leaves its start on the first tick and arrives on the last
    moved = np.abs(np.array(targets) - HOME) > 1e-12
    assert moved[0][delta != 0].all() and not moved[:, delta == 0].any()
    assert s.tick(3.0) is None and s.channel.hold_reason == "idle"


def test_streamer_follows_a_slow_trajectory_closely():
    s = ArmServoStreamer(LIMITS, 100.0, 5.0, HOME)
    goal = HOME + np.r_[0.1, 0, 0, 0, 0, 0]  # 0.1 rad/s: far inside the limits
    s.on_trajectory(ARM_JOINTS, [(goal, 1.0)], now=0.0)
    out = _stream(s, 0.0, 1.5)
    mid = out[49]  # t = 0.5 s: the linear setpoint is HOME + 0.05
    assert abs(mid[0] - (HOME[0] + 0.05)) < 0.005
    np.testing.assert_allclose([q for q in out if q is not None][-1], goal, atol=1e-9)


def test_streamer_brakes_to_rest_under_the_limits_when_commands_go_stale():
    s = ArmServoStreamer(LIMITS, 100.0, stale_command_s=0.3, q_initial=HOME)
    s.on_trajectory(ARM_JOINTS, [(HOME + np.r_[2.0, 0, 0, 0, 0, 0], 2.0)], now=0.0)  # 1 rad/s, never refreshed
    out = _stream(s, 0.0, 1.5)
    targets = [q for q in out if q is not None]
    assert s.channel.hold_reason == "stale_commands"
    v, a, j = _derivatives(targets, HOME)
    assert np.abs(v[-1]).max() < LIMITS.max_jerk_rad_s3 * 0.01 ** 2  # coming to rest within the last tick
    assert np.abs(a).max() <= LIMITS.max_acceleration_rad_s2 + 1e-6 and np.abs(j).max() <= LIMITS.max_jerk_rad_s3 + 1e-6
    moved = targets[-1][0] - HOME[0]
    assert 0.25 < moved < 0.45, moved  # ~0.3 s of motion + the braking distance, far from +2
    assert out[-1] is None  # then nothing is streamed


def test_streamer_brings_a_setpoint_outside_the_margin_back_without_a_jump():
    start = HOME.copy()
    start[1] = LIMITS.upper[1] + 0.015  # inside the URDF range, outside the margin band
    goal = start.copy()
    goal[1] = LIMITS.upper[1] - 0.05
    s = ArmServoStreamer(LIMITS, 100.0, 5.0, start)
    s.on_trajectory(ARM_JOINTS, [(goal, 0.5)], now=0.0)
    out = _stream(s, 0.0, 2.0)
    targets = np.array([q for q in out if q is not None])
    assert np.all(targets[:, 1] <= start[1] + 1e-12)  # never further out
    assert abs(targets[0][1] - start[1]) <= LIMITS.max_jerk_rad_s3 * 0.01 ** 3  # jerk-limited first step
    v, a, _ = _derivatives(targets, start)
    assert np.abs(v).max() <= LIMITS.max_velocity_rad_s + 1e-6
    assert np.all(np.diff(targets[:, 1]) <= 1e-12)  # straight in, no overshoot back out
    np.testing.assert_allclose(targets[-1], goal, atol=1e-9)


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


class FakeClock:
    """One clock for the driver core and the double (monotonic seconds, advanced by the test)."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _core(tmp_path, monkeypatch, clock=None, api_kwargs=None, **overrides):
    control = tmp_path / "control.json"
    monkeypatch.setenv("CAUSEWAY_XARM_DOUBLE_CONTROL", str(control))
    for name in ("LOG", "INITIAL", "LAG_S", "LATENCY_S"):
        monkeypatch.delenv(f"CAUSEWAY_XARM_DOUBLE_{name}", raising=False)
    logs: list[tuple[str, str]] = []
    cfg = XArmDriverConfig(robot_ip="10.0.0.9", **overrides)
    clock = clock or FakeClock()
    factory = lambda ip, **kw: RecordingXArmAPI(ip, clock=clock, **(api_kwargs or {}), **kw)  # noqa: E731
    core = XArmDriverCore(cfg, LIMITS, api_factory=factory, log=lambda lv, m: logs.append((lv, m)), clock=clock)
    return core, control, logs


def _run(core, clock, seconds, dt=0.01):
    """The node's servo loop: a servo tick, then the joint read-back, every dt."""
    for _ in range(int(round(seconds / dt))):
        clock.t += dt
        core.servo_tick()
        core.read_joints()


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
    servo_before = len([c for c in core.api.calls if c["method"] == "set_servo_angle_j"])
    assert servo_before == 0
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.05, 0.1)])
    _run(core, core.clock, 0.8)
    servo = [c for c in core.api.calls if c["method"] == "set_servo_angle_j"]
    assert servo and all(c["kwargs"] == {"is_radian": True} and c["ret"] == 0 for c in servo)
    np.testing.assert_allclose(servo[-1]["args"][0], HOME + 0.05, atol=1e-9)  # arrived, then idle
    assert len(servo) < 70
    # what the driver reads is the measured joints (get_joint_states), not get_servo_angle's targets
    reads = [c for c in core.api.calls if c["method"] in ("get_joint_states", "get_servo_angle")]
    assert reads and all(c["method"] == "get_joint_states" and c["kwargs"] == {"is_radian": True, "num": 2}
                         for c in reads)


def test_joint_states_are_measured_and_lag_the_targets_with_velocity(tmp_path, monkeypatch):
    clock = FakeClock()
    core, _, _ = _core(tmp_path, monkeypatch, clock, stale_command_s=5.0)
    core.start()
    goal = HOME + np.r_[0.3, 0, 0, 0, 0, 0]
    core.on_arm_trajectory(ARM_JOINTS, [(goal, 1.0)])
    _run(core, clock, 0.5)
    target = core.api.get_servo_angle(is_radian=True)[1][:6]  # the SDK's targets (get_joint_pos)
    measured = core.api.get_servo_angle(is_radian=True, is_real=True)[1][:6]  # the encoders
    reading = core.reading
    np.testing.assert_allclose(reading.arm, measured, atol=1e-6)
    lag = target[0] - reading.arm[0]
    assert 0.005 < lag < 0.05, lag  # 0.3 rad/s behind a 30 ms lag + 8 ms latency: ~0.011 rad
    assert 0.2 < reading.arm_velocity[0] < 0.4 and np.abs(reading.arm_velocity[1:]).max() < 1e-9
    _run(core, clock, 1.5)
    np.testing.assert_allclose(core.reading.arm, goal, atol=1e-4)  # settles on the goal
    assert abs(core.reading.arm_velocity[0]) < 0.01
    assert core.fault is None and core.tracking.largest_rad < 0.05


def test_a_blocked_arm_is_a_tracking_fault(tmp_path, monkeypatch):
    clock = FakeClock()
    core, control_file, logs = _core(tmp_path, monkeypatch, clock, stale_command_s=5.0)
    core.start()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + np.r_[0.5, 0, 0, 0, 0, 0], 1.0)])
    _run(core, clock, 0.3)
    assert core.fault is None
    _inject(control_file, {"stall": True})  # the joints stop following
    _run(core, clock, 0.5)
    assert core.fault is not None and core.fault.cause == "tracking_error", core.fault
    assert "joint1 tracking error" in core.fault.detail and "> 0.1 rad" in core.fault.detail
    stop = max(i for i, c in enumerate(core.api.calls) if c["method"] == "set_state")
    assert core.api.calls[stop]["args"] == [4]
    assert not [c for c in core.api.calls[stop:] if c["method"] == "set_servo_angle_j"]
    _run(core, clock, 0.2)
    assert core.reading.t == pytest.approx(clock.t)  # measured joints still read after the fault


def test_tracking_threshold_is_the_parameter(tmp_path, monkeypatch):
    clock = FakeClock()
    core, _, _ = _core(tmp_path, monkeypatch, clock, api_kwargs={"lag_s": 0.2}, max_tracking_error_rad=0.05,
                       stale_command_s=5.0)
    core.start()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + np.r_[0.8, 0, 0, 0, 0, 0], 1.0)])
    _run(core, clock, 1.0)  # at ~1 rad/s a 200 ms lag is ~0.2 rad behind
    assert core.fault is not None and core.fault.cause == "tracking_error"


def test_firmware_without_measured_joint_states_is_refused(tmp_path, monkeypatch):
    core, _, _ = _core(tmp_path, monkeypatch, api_kwargs={"firmware": (1, 8, 3)})
    with pytest.raises(SdkFault, match="firmware 1.8.3 cannot report measured joints"):
        core.start()
    assert "set_servo_angle_j" not in _methods(core) and "motion_enable" not in _methods(core)


def test_double_is_a_first_order_lag_behind_a_latency():
    clock = FakeClock()
    api = RecordingXArmAPI("10.0.0.9", is_radian=True, clock=clock, lag_s=0.05, latency_s=0.01)
    api.motion_enable(True)
    api.set_mode(1)
    api.set_state(0)
    q0 = np.array(api.get_joint_states(is_radian=True, num=2)[1][0][:6])
    assert api.set_servo_angle_j((q0 + 0.1).tolist(), is_radian=True) == 0
    clock.t += 0.009
    assert np.abs(np.array(api.get_joint_states(is_radian=True)[1][0][:6]) - q0).max() < 1e-9  # latency
    clock.t += 0.001 + 0.05  # one time constant after it took effect
    pos, vel = api.get_joint_states(is_radian=True, num=2)[1]
    np.testing.assert_allclose(np.array(pos[:6]) - q0, 0.1 * (1 - np.exp(-1)), atol=1e-6)
    np.testing.assert_allclose(vel[:6], 0.1 * np.exp(-1) / 0.05, atol=1e-4)
    np.testing.assert_allclose(api.get_servo_angle(is_radian=True)[1][:6], q0 + 0.1, atol=1e-6)  # the target
    assert len(api.get_joint_states(is_radian=True, num=3)[1]) == 3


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
    clock = FakeClock()
    core, control_file, logs = _core(tmp_path, monkeypatch, clock)
    core.start()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.05, 1.0)])
    for k in range(3):
        clock.t += 0.01
        assert core.servo_tick() is not None
    _inject(control_file, control)
    for k in range(3, 10):
        clock.t += 0.01
        core.read_joints()  # the double fires the error callback here, before the next servo call
        core.servo_tick()
    assert core.fault is not None and cause in core.fault.detail
    m = _methods(core)
    stop = len(m) - 1 - m[::-1].index("set_state")
    assert core.api.calls[stop]["args"] == [4]
    assert "set_servo_angle_j" not in [c["method"] for c in core.api.calls[stop:] if c["ret"] == 0]
    assert core.on_arm_trajectory(ARM_JOINTS, [(HOME, 1.0)]) == "ignored: faulted"
    assert any(lv == "error" and "set_state(4)" in msg for lv, msg in logs)


def test_controller_warning_alone_does_not_stop(tmp_path, monkeypatch):
    clock = FakeClock()
    core, control_file, logs = _core(tmp_path, monkeypatch, clock)
    core.start()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.05, 1.0)])
    _inject(control_file, {"warn_code": 10})
    for k in range(5):
        clock.t += 0.01
        core.servo_tick()
    assert core.fault is None and core.servo_commands >= 4
    assert any(lv == "warn" and "warn_code 10" in msg for lv, msg in logs)


MOTION_CALLS = ("clean_error", "clean_warn", "motion_enable", "set_mode", "set_state", "set_servo_angle_j",
                "set_gripper_enable", "set_gripper_position")


def test_connect_moves_nothing_and_clears_nothing(tmp_path, monkeypatch):
    clock = FakeClock()
    core, _, _ = _core(tmp_path, monkeypatch, clock)
    core.connect()
    assert not [m for m in _methods(core) if m in MOTION_CALLS]
    assert core.on_arm_trajectory(ARM_JOINTS, [(HOME + 0.1, 0.5)]) == "ignored: motion not enabled"
    assert core.on_gripper_trajectory(["drive_joint"], [([0.85], 0.5)]) == "ignored: motion not enabled"
    _run(core, clock, 0.3)
    assert core.gripper_tick() is None
    assert not [m for m in _methods(core) if m in MOTION_CALLS]
    np.testing.assert_allclose(core.reading.arm, HOME, atol=1e-9)  # measured joints are read all the same
    assert core.fault is None and not core.enabled


def test_an_error_present_at_start_is_a_fault_until_enabled(tmp_path, monkeypatch):
    clock = FakeClock()
    core, control_file, _ = _core(tmp_path, monkeypatch, clock)
    _inject(control_file, {"error_code": 22})  # the controller is in error before the driver starts
    core.connect()
    assert core.fault is not None and core.fault.cause == "controller_error" and "error_code 22" in core.fault.detail
    assert "clean_error" not in _methods(core)  # a restart does not clear it on its own
    core.enable()  # the operator's step clears it
    m = _methods(core)
    assert m.index("clean_error") < m.index("motion_enable") < m.index("set_mode")
    assert core.fault is None and core.enabled
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + np.r_[0.05, 0, 0, 0, 0, 0], 0.5)])
    _run(core, clock, 0.2)
    assert core.servo_commands > 0


def test_a_fault_latches_until_enable_and_streaming_restarts_from_the_measured_joints(tmp_path, monkeypatch):
    clock = FakeClock()
    core, control_file, _ = _core(tmp_path, monkeypatch, clock, stale_command_s=5.0)
    core.start()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + np.r_[0.5, 0, 0, 0, 0, 0], 1.0)])
    _run(core, clock, 0.3)
    _inject(control_file, {"error_code": 31})
    _run(core, clock, 0.1)
    assert core.fault is not None and not core.enabled
    n_servo = _methods(core).count("set_servo_angle_j")
    assert core.on_arm_trajectory(ARM_JOINTS, [(HOME, 1.0)]) == "ignored: faulted"
    _run(core, clock, 1.0)  # nothing commands the arm on its own, and it is still read
    assert _methods(core).count("set_servo_angle_j") == n_servo and core.reading.t == pytest.approx(clock.t)
    assert _methods(core).count("clean_error") == 1  # only the operator's enable cleans
    core.enable()
    assert core.fault is None and core.enabled and _methods(core).count("clean_error") == 2
    measured = core.reading.arm.copy()
    np.testing.assert_allclose(core.arm.setpoint, measured)  # from where the arm is, not the old target
    core.on_arm_trajectory(ARM_JOINTS, [(measured + np.r_[0.02, 0, 0, 0, 0, 0], 0.5)])
    _run(core, clock, 0.1)
    assert _methods(core).count("set_servo_angle_j") > n_servo


def test_a_refused_enable_keeps_motion_disabled(tmp_path, monkeypatch):
    core, control_file, logs = _core(tmp_path, monkeypatch)
    core.connect()
    _inject(control_file, {"return_codes": {"motion_enable": 11}})
    with pytest.raises(SdkFault, match="motion_enable returned code 11"):
        core.enable()
    assert not core.enabled and core.fault.cause == "enable_failed"
    assert core.on_arm_trajectory(ARM_JOINTS, [(HOME, 1.0)]).startswith("ignored")
    assert any(lv == "error" and "enable failed" in m for lv, m in logs)


def test_disable_stops_commanding(tmp_path, monkeypatch):
    clock = FakeClock()
    core, _, _ = _core(tmp_path, monkeypatch, clock, stale_command_s=5.0)
    core.start()
    core.on_arm_trajectory(ARM_JOINTS, [(HOME + np.r_[0.5, 0, 0, 0, 0, 0], 1.0)])
    _run(core, clock, 0.2)
    core.disable("deactivated")
    assert core.api.calls[-1]["method"] == "set_state" and core.api.calls[-1]["args"] == [4]
    n = _methods(core).count("set_servo_angle_j")
    _run(core, clock, 0.2)
    assert _methods(core).count("set_servo_angle_j") == n and core.fault is None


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
