"""xarm_driver: the installed ``causeway_ros xarm_driver`` executable, as a separate process
over real DDS, streaming to the recording XArmAPI double (causeway_ros.xarm_api_double).

One driver run walks through the phases in order (each marks its start on the monotonic clock,
which the double's call log shares): start-up (nothing moves or is cleared; /diagnostics says motion
disabled), the operator's ``causeway arm enable``, interpolated streaming, gripper, an empty trajectory
rejected (JTC: the motion continues) then a hold (one point at the measured joints), hold on stale
commands, a trajectory beyond the joint limits, an injected controller error (latched: ERROR on
/diagnostics, trajectories ignored, joint states go on, until ``causeway arm enable``), a stalled
arm (tracking fault, latched the same way), and SIGINT. The
checks read the double's JSON-lines call log and the /joint_states seen here: the joint states are
the double's *measured* joints (a first-order lag behind the servo targets, with velocities), and
the servo targets keep safety.yaml's velocity and acceleration limits (ruckig).
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
CAUSEWAY = REPO / ".venv" / "bin" / "causeway"
EXE = REPO / "ros2_ws" / "install" / "causeway_ros" / "lib" / "causeway_ros" / "xarm_driver"
ARM = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
SERVO_RATE_HZ = 100.0  # hardware_config/config/xarm_driver.yaml default, not overridden here
STALE_MS = 1500.0  # longer than phase A's 1 s trajectory, which is never refreshed
MAX_STEP = 1.0 / SERVO_RATE_HZ  # safety.yaml max_joint_velocity_rad_s = 1.0
MAX_ACCEL_STEP = 10.0 / SERVO_RATE_HZ ** 2  # safety.yaml max_joint_acceleration_rad_s2 = 10: per tick, squared


def _trajectory(names, points):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.joint_names = list(names)
    for positions, t in points:
        pt = JointTrajectoryPoint()
        pt.positions = [float(v) for v in positions]
        ns = int(round(t * 1e9))
        pt.time_from_start = Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg.points.append(pt)
    return msg


def _arm_cli(env, action, timeout=60):
    """``causeway arm <action>`` in its own process, as an operator runs it."""
    done = subprocess.run([str(CAUSEWAY), "arm", action], env=env, capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout + done.stderr


def _distance_to_polyline(x, vertices):
    best = np.inf
    for a, b in zip(vertices, vertices[1:]):
        ab = b - a
        s = np.clip(np.dot(x - a, ab) / np.dot(ab, ab), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(x - (a + s * ab))))
    return best


@pytest.mark.ros
def test_xarm_driver_against_recording_double(ros_env, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.srv import DescribeParameters, GetParameters
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from causeway_ros.xarm_driver import PARAMETER_DESCRIPTIONS
    from causeway_ros.xarm_driver_core import JointLimits

    assert EXE.is_file(), f"colcon did not install {EXE} (run scripts/build_ws.sh)"
    calls_path, control = tmp_path / "calls.jsonl", tmp_path / "control.json"
    env = dict(ros_env, CAUSEWAY_XARM_DOUBLE_LOG=str(calls_path), CAUSEWAY_XARM_DOUBLE_CONTROL=str(control))
    log_path = tmp_path / "xarm_driver.log"
    child = subprocess.Popen(
        [str(EXE), "--ros-args", "-p", "robot_ip:=192.0.2.10",
         "-p", "api_factory:=causeway_ros.xarm_api_double:RecordingXArmAPI", "-p", f"stale_command_ms:={STALE_MS}"],
        env=env, stdout=open(log_path, "w"), stderr=subprocess.STDOUT,
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    states: list[tuple[float, JointState]] = []
    marks: dict[str, float] = {}
    try:
        node = rclpy.create_node("test_xarm_driver_client", context=context)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        arm_pub = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", qos)
        grip_pub = node.create_publisher(JointTrajectory, "/xarm_gripper_traj_controller/joint_trajectory", qos)
        # A default (reliable) subscription, as a user's node or a tool makes: it matches only a
        # reliable publisher, which the driver is (as joint_state_broadcaster).
        node.create_subscription(JointState, "/joint_states", lambda m: states.append((time.monotonic(), m)), 10)
        diags: list[tuple[float, int, str, dict]] = []  # (when, level, message, values)
        node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(
            (time.monotonic(), st.level[0], st.message, {kv.key: kv.value for kv in st.values})
            for st in m.status if st.name == "xarm_driver: arm"), 10)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def spin(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.01)

        def spin_until(settled, timeout: float = 5.0) -> None:
            """Spin until ``settled()`` (a check on the latest state) or ``timeout``: where a test
            waits for motion to end, not for a time to pass (a loaded machine delivers late)."""
            end = time.monotonic() + timeout
            while time.monotonic() < end and not settled():
                executor.spin_once(timeout_sec=0.01)

        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and not (
            states and arm_pub.get_subscription_count() and grip_pub.get_subscription_count()
        ):
            assert child.poll() is None, log_path.read_text()
            spin(0.1)
        assert states, "no /joint_states from xarm_driver:\n" + log_path.read_text()

        # --- parameters: declared with descriptions, YAML defaults, -p override
        describe = node.create_client(DescribeParameters, "/xarm_driver/describe_parameters")
        get = node.create_client(GetParameters, "/xarm_driver/get_parameters")
        assert describe.wait_for_service(timeout_sec=10) and get.wait_for_service(timeout_sec=10)
        names = sorted(PARAMETER_DESCRIPTIONS)
        fut = describe.call_async(DescribeParameters.Request(names=names))
        executor.spin_until_future_complete(fut, timeout_sec=10)
        assert [d.description for d in fut.result().descriptors] == [PARAMETER_DESCRIPTIONS[n] for n in names]
        fut = get.call_async(GetParameters.Request(names=["stale_command_ms", "servo_rate_hz", "robot_ip"]))
        executor.spin_until_future_complete(fut, timeout_sec=10)
        vals = fut.result().values
        assert (vals[0].double_value, vals[1].double_value, vals[2].string_value) == (STALE_MS, SERVO_RATE_HZ, "192.0.2.10")

        # --- start-up moved nothing and cleared nothing: motion waits for the operator
        spin(1.2)
        assert diags and diags[-1][1] == 1 and "motion disabled" in diags[-1][2], diags[-1:]
        before = [json.loads(line)["method"] for line in calls_path.read_text().splitlines()]
        assert not {"clean_error", "clean_warn", "motion_enable", "set_mode", "set_servo_angle_j"} & set(before), before
        q_pre = np.array(states[-1][1].position[:6])
        arm_pub.publish(_trajectory(ARM, [(q_pre + 0.05, 0.5)]))  # ignored: not enabled
        spin(0.7)
        np.testing.assert_allclose(states[-1][1].position[:6], q_pre, atol=1e-9)
        marks["enable"] = time.monotonic()
        rc_enable, said = _arm_cli(env, "enable")
        assert rc_enable == 0 and "enabled; OK" in said, said
        spin(0.3)
        assert diags[-1][1] == 0 and diags[-1][3]["lifecycle_state"] == "active", diags[-1]

        msg0 = states[-1][1]
        assert list(msg0.name) == [*ARM, "drive_joint"]
        q0 = np.array(msg0.position[:6])
        assert msg0.position[6] == pytest.approx(0.0, abs=1e-3)  # gripper open (850 pulses)

        # --- A: interpolated streaming through two points (≤ 0.2 rad/s: no step limiting)
        p1 = q0 + np.array([0.10, 0.05, -0.05, 0.10, -0.05, 0.10])
        p2 = p1 + np.array([0.10, -0.05, 0.05, -0.10, 0.05, 0.00])
        marks["A"] = time.monotonic()
        arm_pub.publish(_trajectory(ARM, [(p1, 0.5), (p2, 1.0)]))
        spin(0.6)
        mid_a = states[-1]  # moving: measured joints and their velocity
        spin_until(lambda: np.abs(np.array(states[-1][1].position[:6]) - p2).max() < 1e-4
                   and np.abs(states[-1][1].velocity[:6]).max() < 0.01)
        np.testing.assert_allclose(states[-1][1].position[:6], p2, atol=1e-4)  # settled (30 ms lag)
        assert len(mid_a[1].velocity) == 7 and 0.1 < abs(mid_a[1].velocity[0]) < 0.3, list(mid_a[1].velocity)
        assert np.abs(states[-1][1].velocity[:6]).max() < 0.01

        # --- B: gripper closes (drive_joint 0.85 → 0 pulses)
        marks["B"] = time.monotonic()
        grip_pub.publish(_trajectory(["drive_joint"], [([0.85], 0.3)]))
        spin_until(lambda: abs(states[-1][1].position[6] - 0.85) < 0.01)
        assert states[-1][1].position[6] == pytest.approx(0.85, abs=0.01)

        # --- C: an empty trajectory is rejected mid-motion (Jazzy's JTC discards it: the arm goes on);
        # a one-point trajectory at the measured joints (the policy node's hold) stops it there
        from causeway_ros.ros_conversions import hold_trajectory

        q_c = np.array(states[-1][1].position[:6])
        marks["C"] = time.monotonic()
        arm_pub.publish(_trajectory(ARM, [(q_c + np.r_[0.3, 0, 0, 0, 0, 0], 3.0)]))
        spin(0.25)
        marks["C_empty"] = time.monotonic()
        arm_pub.publish(_trajectory(ARM, []))
        spin(0.4)
        q_hold = np.array(states[-1][1].position[:6])
        assert 0.05 < q_hold[0] - q_c[0] < 0.09, q_hold[0] - q_c[0]  # still moving at 0.1 rad/s after 0.65 s
        marks["C_hold"] = time.monotonic()
        arm_pub.publish(hold_trajectory(q_hold, 0.1))
        spin(0.8)
        held_c = np.array(states[-1][1].position[:6])
        np.testing.assert_allclose(held_c, q_hold, atol=1e-4)  # stopped at the measured joints, far from +0.3

        # --- D: no refresh → stale after STALE_MS while moving → hold
        q_d = np.array(states[-1][1].position[:6])
        marks["D"] = time.monotonic()
        arm_pub.publish(_trajectory(ARM, [(q_d + np.r_[0.4, 0, 0, 0, 0, 0], 4.0)]))
        spin(STALE_MS / 1000 + 0.5)
        moved_d = states[-1][1].position[0] - q_d[0]
        assert 0.12 < moved_d < 0.18, moved_d  # ≈ 0.1 rad/s × 1.5 s, far from +0.4

        # --- E: a point beyond joint2's limit is rejected (nothing streamed)
        marks["E"] = time.monotonic()
        bad = q_d.copy()
        bad[1] = 2.5
        arm_pub.publish(_trajectory(ARM, [(bad, 1.0)]))
        spin(0.5)

        # --- F: an injected controller error while streaming → set_state(4), node stays up
        marks["F"] = time.monotonic()
        arm_pub.publish(_trajectory(ARM, [(q_d, 2.0)]))
        spin(0.2)
        marks["F_error"] = time.monotonic()
        control.write_text(json.dumps({"error_code": 31}))
        spin(0.6)
        assert child.poll() is None, "driver died on an SDK error:\n" + log_path.read_text()
        assert any(t > marks["F_error"] + 0.3 for t, _ in states), "no /joint_states after the fault"
        errors = [d for d in diags if d[0] > marks["F_error"] and d[1] == 2]
        # named whichever way the driver saw it first: the SDK's error callback or the next servo call's code 1
        assert errors and "controller error_code 31" in errors[0][2]
        assert errors[0][3]["fault_cause"] in ("controller_error", "sdk_error")
        assert diags[-1][1] == 2 and diags[-1][3]["lifecycle_state"] == "inactive", diags[-1]  # latched
        q_f = np.array(states[-1][1].position[:6])
        marks["F_ignored"] = time.monotonic()
        arm_pub.publish(_trajectory(ARM, [(q_f + 0.05, 0.5)]))  # ignored while faulted
        spin(1.0)
        np.testing.assert_allclose(states[-1][1].position[:6], q_f, atol=1e-9)  # nothing moved on its own
        rc_status, said = _arm_cli(env, "status")
        assert rc_status == 0 and "inactive; ERROR: fault (" in said and "error_code 31" in said, said

        # --- F2: the operator's enable clears the error; motion again
        marks["F_enable"] = time.monotonic()
        rc_enable, said = _arm_cli(env, "enable")
        assert rc_enable == 0 and "enabled; OK" in said, said
        spin(0.3)
        q_f2 = np.array(states[-1][1].position[:6])
        arm_pub.publish(_trajectory(ARM, [(q_f2 + np.r_[0.05, 0, 0, 0, 0, 0], 0.5)]))
        spin_until(lambda: abs(states[-1][1].position[0] - q_f2[0] - 0.05) < 1e-3)
        assert states[-1][1].position[0] - q_f2[0] == pytest.approx(0.05, abs=1e-3)

        # --- H: a stalled arm is a tracking fault, latched the same way
        q_h = np.array(states[-1][1].position[:6])
        arm_pub.publish(_trajectory(ARM, [(q_h + np.r_[0.5, 0, 0, 0, 0, 0], 1.0)]))
        spin(0.2)
        marks["H_stall"] = time.monotonic()
        control.write_text(json.dumps({"stall": True}))
        spin(0.8)
        tracking = [d for d in diags if d[0] > marks["H_stall"] and d[1] == 2]
        assert tracking and tracking[0][3]["fault_cause"] == "tracking_error" and "tracking error" in tracking[0][2]
        assert any(t > marks["H_stall"] + 0.5 for t, _ in states), "no /joint_states after the tracking fault"
        marks["F_end"] = time.monotonic()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        # --- G: SIGINT → mode 0, state 4, disconnect, exit 0
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
        try:
            rc = child.wait(timeout=15)
        except subprocess.TimeoutExpired:
            child.kill()
            rc = None
    out = log_path.read_text()
    assert rc == 0, out
    calls = [json.loads(line) for line in calls_path.read_text().splitlines()]
    methods = [c["method"] for c in calls]
    servo = [c for c in calls if c["method"] == "set_servo_angle_j"]
    ok_servo = [c for c in servo if c["ret"] == 0]

    def targets(t0, t1):
        return [(c["mono"], np.array(c["args"][0])) for c in ok_servo if t0 <= c["mono"] < t1]

    # start-up: nothing but reads before the operator's enable; the enable: clean errors/warnings,
    # motion_enable, servo mode 1, state 0 — all before the first target
    pre = [c["method"] for c in calls if c["mono"] < marks["enable"]]
    assert not {"clean_error", "clean_warn", "motion_enable", "set_mode", "set_state", "set_servo_angle_j"} & set(pre)
    assert "get_joint_states" in pre
    first_servo = methods.index("set_servo_angle_j")
    startup = [(c["method"], c["args"], c["kwargs"]) for c in calls[:first_servo]]
    order = [("clean_error", [], {}), ("clean_warn", [], {}), ("motion_enable", [], {"enable": True}),
             ("set_mode", [1], {}), ("set_state", [0], {})]
    positions = [startup.index(x) for x in order]
    assert positions == sorted(positions), startup
    assert all(c["kwargs"] == {"is_radian": True} for c in servo)

    # A: rate, following the interpolation between the points (within ruckig's lag), arrival
    a = targets(marks["A"], marks["B"])
    mono = np.array([t for t, _ in a])
    interval = float(np.median(np.diff(mono)))
    assert 0.5 / SERVO_RATE_HZ < interval < 2.0 / SERVO_RATE_HZ, f"median servo interval {interval * 1000:.1f} ms"
    path = [q0, p1, p2]
    assert max(_distance_to_polyline(q, path) for _, q in a) < 0.01  # ≤ 0.2 rad/s: a few mrad of lag
    seg1 = [q for _, q in a if 0.05 < np.linalg.norm(q - q0) and np.linalg.norm(q - p1) > 0.05
            and _distance_to_polyline(q, [q0, p1]) < _distance_to_polyline(q, [p1, p2])]
    seg2 = [q for _, q in a if np.linalg.norm(q - p1) > 0.05 and np.linalg.norm(q - p2) > 0.05
            and _distance_to_polyline(q, [p1, p2]) < _distance_to_polyline(q, [q0, p1])]
    assert len(seg1) >= 10 and len(seg2) >= 10, (len(seg1), len(seg2))  # strictly between the points
    near_quarter = [q for t, q in a if abs(t - (marks["A"] + 0.25)) < 0.006]
    assert near_quarter and np.abs(near_quarter[0] - (q0 + p1) / 2).max() < 0.03  # timed from receipt
    np.testing.assert_allclose(a[-1][1], p2, atol=1e-9)
    # the /joint_states are the measured joints (get_joint_states), behind the servo targets
    t_mid, msg_mid = mid_a
    reads = [c for c in calls if c["method"] == "get_joint_states" and c["mono"] <= t_mid and c["ret"][0] == 0]
    assert all(c["kwargs"] == {"is_radian": True, "num": 2} for c in calls if c["method"] == "get_joint_states")
    assert "get_servo_angle" not in methods
    match = [c for c in reads if np.abs(np.array(c["ret"][1][0][:6]) - np.array(msg_mid.position[:6])).max() < 1e-6]
    assert match, "a /joint_states sample that no get_joint_states returned"
    sent_before = [q for t, q in a if t <= match[-1]["mono"]]
    assert np.abs(sent_before[-1] - np.array(msg_mid.position[:6])).max() > 1e-4  # lag: measured ≠ target

    # B: gripper pulses decrease 850 → 0, never waiting on arm motion; drive_joint 0.85 ↔ 0 pulses
    grip = [c for c in calls if c["method"] == "set_gripper_position" and c["mono"] >= marks["B"]
            and c["mono"] < marks["C"]]
    pulses = [c["args"][0] for c in grip]
    assert pulses[-1] == 0.0 and pulses[0] >= 500 and all(b < a_ for a_, b in zip(pulses, pulses[1:])), pulses
    assert len(pulses) <= 6  # at the 10 Hz gripper rate and only on change, not at the servo rate
    assert all(c["kwargs"]["wait"] is False and c["kwargs"]["wait_motion"] is False for c in grip)

    # C: streaming on through the empty trajectory (rejected, logged); after the hold, the targets
    # only close the gap to the measured joints and end there
    c_through = targets(marks["C_empty"], marks["C_hold"])
    assert len(c_through) >= 20 and c_through[-1][1][0] > c_through[0][1][0] + 0.02, len(c_through)
    assert "arm trajectory rejected (the motion in progress continues): Empty trajectory received." in out
    c_after = targets(marks["C_hold"], marks["D"])
    gap = float(np.abs(c_through[-1][1] - q_hold).max())  # + a tick or two at 0.1 rad/s before the receipt
    assert all(float(np.abs(q - q_hold).max()) <= gap + 0.003 for _, q in c_after), (gap, c_after)
    assert c_after and np.abs(c_after[-1][1] - q_hold).max() < 1e-9
    assert c_after[-1][0] < marks["C_hold"] + 0.3  # then nothing: holding

    # D: streaming for ~STALE_MS, then nothing
    d = targets(marks["D"], marks["E"])
    last_d = d[-1][0] - marks["D"]
    assert STALE_MS / 1000 - 0.05 < last_d < STALE_MS / 1000 + 0.15, last_d  # + braking to rest
    assert "no arm trajectory for 1.5 s while moving: holding (braking to rest)" in out

    # E: rejected, nothing streamed
    assert targets(marks["E"], marks["F"]) == []
    assert "joint2 = 2.5000 rad outside" in out

    # F: set_state(4) after the error, no accepted target after it
    stop = [c for c in calls if c["method"] == "set_state" and c["args"] == [4] and marks["F_error"] <= c["mono"]]
    assert stop, out
    assert targets(stop[0]["mono"], marks["F_enable"]) == []  # latched: nothing until the operator's enable
    assert targets(marks["F"], marks["F_error"])  # it was streaming when the error came
    cleans = [c["mono"] for c in calls if c["method"] == "clean_error"]
    assert len(cleans) == 2 and marks["enable"] < cleans[0] < marks["A"] and cleans[1] > marks["F_enable"]
    # H: set_state(4) on the tracking fault, no target after it
    stop_h = [c for c in calls if c["method"] == "set_state" and c["args"] == [4] and c["mono"] >= marks["H_stall"]]
    assert stop_h and targets(stop_h[0]["mono"], float("inf")) == []
    assert "tracking error" in out
    # named whichever way the driver saw it first: the SDK's error callback or the next servo call's code 1
    assert "controller error_code 31" in out, out

    # every target streamed: inside the joint limits (minus margin) and within the per-tick step
    limits = JointLimits.from_config_files()
    all_q = np.array([c["args"][0] for c in ok_servo])
    assert np.all(all_q >= limits.lower - 1e-12) and np.all(all_q <= limits.upper + 1e-12)
    assert np.abs(np.diff(all_q, axis=0)).max() <= MAX_STEP + 1e-9
    assert np.abs(np.diff(all_q, n=2, axis=0)).max() <= MAX_ACCEL_STEP + 1e-9  # ruckig's acceleration limit

    # G: shutdown sequence
    tail = [(c["method"], c["args"]) for c in calls if c["mono"] > marks["F_end"]]
    names = [m for m, _ in tail]
    assert ("set_mode", [0]) in tail and names[-1] == "disconnect"
    i_mode, i_state = tail.index(("set_mode", [0])), max(i for i, x in enumerate(tail) if x == ("set_state", [4]))
    assert i_mode < i_state < len(tail) - 1
    assert "xArm released: mode 0, state 4, disconnected" in out and "stopped (SIGINT)" in out


def _start_driver(env, log_path, *extra):
    return subprocess.Popen(
        [str(EXE), "--ros-args", "-p", "robot_ip:=192.0.2.10",
         "-p", "api_factory:=causeway_ros.xarm_api_double:RecordingXArmAPI", *extra],
        env=env, stdout=open(log_path, "w"), stderr=subprocess.STDOUT,
    )


def _wait_for_line(log_path, text, child, seconds=30.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if text in log_path.read_text():
            return True
        if child.poll() is not None:
            return False
        time.sleep(0.1)
    return False


@pytest.mark.ros
def test_xarm_driver_sigterm_releases_the_arm(ros_env, tmp_path):
    calls_path, log_path = tmp_path / "calls.jsonl", tmp_path / "xarm_driver.log"
    child = _start_driver(dict(ros_env, CAUSEWAY_XARM_DOUBLE_LOG=str(calls_path)), log_path)
    try:
        assert _wait_for_line(log_path, "motion disabled until enabled", child), log_path.read_text()
        child.send_signal(signal.SIGTERM)
        rc = child.wait(timeout=15)
    finally:
        if child.poll() is None:
            child.kill()
    out = log_path.read_text()
    assert rc == 0 and "stopped (SIGTERM)" in out, out
    tail = [(c["method"], c["args"]) for c in map(json.loads, calls_path.read_text().splitlines())][-4:]
    assert [t[0] for t in tail] == ["set_mode", "set_state", "release_error_warn_changed_callback", "disconnect"]
    assert tail[0][1] == [0] and tail[1][1] == [4]


@pytest.mark.ros
def test_xarm_driver_refused_enable_keeps_motion_disabled_and_still_releases(ros_env, tmp_path):
    calls_path, log_path, control = tmp_path / "calls.jsonl", tmp_path / "xarm_driver.log", tmp_path / "control.json"
    control.write_text(json.dumps({"return_codes": {"motion_enable": 11}}))
    env = dict(ros_env, CAUSEWAY_XARM_DOUBLE_LOG=str(calls_path), CAUSEWAY_XARM_DOUBLE_CONTROL=str(control))
    child = _start_driver(env, log_path)
    try:
        assert _wait_for_line(log_path, "motion disabled until enabled", child), log_path.read_text()
        rc_enable, said = _arm_cli(env, "enable")
        assert rc_enable == 1 and "enable FAILED" in said and "motion_enable returned code 11" in said, said
        assert child.poll() is None, log_path.read_text()  # the driver stays up, disabled
        child.send_signal(signal.SIGTERM)
        rc = child.wait(timeout=15)
    finally:
        if child.poll() is None:
            child.kill()
    out = log_path.read_text()
    assert rc == 0 and "enable failed, motion stays disabled" in out, out
    calls = [(c["method"], c["args"]) for c in map(json.loads, calls_path.read_text().splitlines())]
    methods = [m for m, _ in calls]
    assert "set_servo_angle_j" not in methods and ("set_mode", [1]) not in calls
    assert calls[-4:][0] == ("set_mode", [0]) and calls[-4:][1] == ("set_state", [4]) and methods[-1] == "disconnect"


@pytest.mark.ros
def test_xarm_driver_restarted_after_a_fault_moves_nothing_until_enabled(ros_env, tmp_path):
    """The link drops mid-stream (set_servo_angle_j raises): a fault, set_state(4). The driver is
    restarted while the controller still reports its error: it comes up faulted (ERROR on
    /diagnostics), cleans nothing, enables nothing and ignores trajectories; only the operator's
    enable brings motion back."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    control = tmp_path / "control.json"
    control.write_text("{}")
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("test_xarm_driver_restart", context=context)
    arm_pub = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory",
                                    QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    states: list = []
    diags: list = []
    node.create_subscription(JointState, "/joint_states", lambda m: states.append(np.array(m.position[:6])), 10)
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(
        (st.level[0], st.message) for st in m.status if st.name == "xarm_driver: arm"), 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    def run(tag):
        calls, log = tmp_path / f"calls_{tag}.jsonl", tmp_path / f"driver_{tag}.log"
        env = dict(ros_env, CAUSEWAY_XARM_DOUBLE_LOG=str(calls), CAUSEWAY_XARM_DOUBLE_CONTROL=str(control))
        child = _start_driver(env, log, "-p", "stale_command_ms:=3000.0")
        deadline = time.monotonic() + 40
        states.clear()
        while time.monotonic() < deadline and not (states and arm_pub.get_subscription_count()):
            assert child.poll() is None, log.read_text()
            spin(0.1)
        assert states, log.read_text()
        return child, env, calls, log

    children = []
    try:
        child, env, calls1, log1 = run("first")
        children.append(child)
        assert _arm_cli(env, "enable")[0] == 0
        q = states[-1]
        arm_pub.publish(_trajectory(ARM, [(q + np.r_[0.3, 0, 0, 0, 0, 0], 2.0)]))
        spin(0.5)
        control.write_text(json.dumps({"raise_on": "set_servo_angle_j", "error_code": 3}))  # link down + error
        spin(0.5)
        assert diags and diags[-1][0] == 2, diags[-1:]
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=15) == 0, log1.read_text()

        control.write_text(json.dumps({"error_code": 3}))  # the link is back; the controller still in error
        diags.clear()
        child, env, calls2, log2 = run("restart")
        children.append(child)
        spin(1.2)
        assert diags and diags[-1][0] == 2 and "error_code 3" in diags[-1][1], diags[-1:]
        q = states[-1]
        arm_pub.publish(_trajectory(ARM, [(q + np.r_[0.1, 0, 0, 0, 0, 0], 0.5)]))
        spin(1.0)
        np.testing.assert_allclose(states[-1], q, atol=1e-9)  # nothing moved on its own
        methods = [json.loads(line)["method"] for line in calls2.read_text().splitlines()]
        assert not {"clean_error", "clean_warn", "motion_enable", "set_mode", "set_servo_angle_j"} & set(methods)
        rc, said = _arm_cli(env, "enable")
        assert rc == 0 and "enabled; OK" in said, said
        q = states[-1]
        arm_pub.publish(_trajectory(ARM, [(q + np.r_[0.05, 0, 0, 0, 0, 0], 0.5)]))
        spin(1.0)
        assert states[-1][0] - q[0] == pytest.approx(0.05, abs=1e-3)  # motion only after the operator's step
        t_disable = time.monotonic()
        rc, said = _arm_cli(env, "disable")  # and the operator can take it away again
        assert rc == 0 and "disabled; WARN: motion disabled (inactive)" in said, said
        q = states[-1]
        arm_pub.publish(_trajectory(ARM, [(q + np.r_[0.05, 0, 0, 0, 0, 0], 0.5)]))
        spin(1.0)
        np.testing.assert_allclose(states[-1], q, atol=1e-6)
        after = [json.loads(line) for line in calls2.read_text().splitlines()]
        after = [c for c in after if c["mono"] > t_disable]
        assert any(c["method"] == "set_state" and c["args"] == [4] for c in after)
        assert not [c for c in after if c["method"] == "set_servo_angle_j" and c["mono"] > t_disable + 0.5]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        for c in children:
            if c.poll() is None:
                c.send_signal(signal.SIGTERM)
                try:
                    c.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    c.kill()
