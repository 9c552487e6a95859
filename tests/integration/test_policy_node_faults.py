"""policy_node under bad input: separate process, real DDS, a fake robot in the test.

Each case checks what the node did (commands, holds, status counts) and that it is still alive
afterwards. The policy is an UNTRAINED development bundle: these tests are about the node's
mechanics and the safety envelope, not about behaviour.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from support.fake_robot import HOME_Q, FakeRobot

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"

pytestmark = [pytest.mark.ros, pytest.mark.models, pytest.mark.slow]

POLICY_NODE = INSTALL / "causeway_ros" / "lib" / "causeway_ros" / "policy_node"
PARAMS = REPO / "hardware_config" / "config" / "policy_node.yaml"


def start_node(bundle: Path, env: dict, log: Path, **params) -> subprocess.Popen:
    args = [str(POLICY_NODE), "--ros-args", "--params-file", str(PARAMS), "-p", f"policy:={bundle}",
            "-p", "device:=cpu"]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    env = dict(env, PYTHONPATH=f"{REPO / 'tests'}{os.pathsep}{env.get('PYTHONPATH', '')}")
    return subprocess.Popen(args, env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT)


def stop(proc: subprocess.Popen) -> int:
    proc.send_signal(2)
    try:
        return proc.wait(20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return -9


def test_faults_are_held_counted_and_survived(dev_bundle, ros_env, tmp_path):
    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log)
    robot = FakeRobot()
    try:
        # Up and streaming: an instruction of the library → commands flow, status says which task.
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() > 0 or proc.poll() is not None, 180), log.read_text()
        assert proc.poll() is None, log.read_text()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 5, 120), log.read_text()
        s = robot.last_status()
        assert s.target_task == "plate" and s.instruction_known

        # Unknown instruction (unknown_instruction: hold, the robot's default): the arm holds at the
        # measured joints, the status says why, no motion until an instruction names a task.
        robot.instruct("dance the tango")
        assert robot.spin_until(lambda: robot.last_status().instruction == "dance the tango", 20)
        t = time.monotonic()
        robot.spin_for(1.5)
        assert robot.holds(t - 0.5), "no hold on an unknown instruction"
        assert not robot.moves(t + 0.2), "the arm moved on an unknown instruction"
        s = robot.last_status()
        assert not s.instruction_known and s.target_task == "" and s.mode == "hold"
        assert "unknown instruction: holding" in s.message and robot.rejections().get("unknown_instruction", 0) > 0

        # A 10 kB instruction: rejected with a message, the previous instruction stays in force.
        robot.instruct("x" * 10_000)
        assert robot.spin_until(lambda: "rejected" in robot.last_status().message, 20)
        assert robot.spin_until(lambda: robot.last_status().instruction == "dance the tango", 20)

        # A burst of 100 instructions in one second: all handled, the last one wins.
        texts = ["press the button", "put the corn in the drawer", "put the bowl on the shelf"]
        for i in range(100):
            robot.instruct(texts[i % 3] if i < 99 else "put the bowl on the plate")
            robot.spin_for(0.01)
        assert robot.spin_until(lambda: robot.last_status().instruction == "put the bowl on the plate"
                                and robot.last_status().target_task == "plate", 30)
        assert proc.poll() is None

        # Stale joint states: a hold (one point at the last measured joints: Jazzy's JTC discards an
        # empty trajectory), no motion commands while stale, counted.
        before = robot.rejections().get("stale_joint_states", 0)
        robot.publish["joints"] = False
        t_off = time.monotonic()
        robot.spin_for(1.5)
        assert robot.holds(t_off), "no hold (one-point trajectory at the measured joints) when joint states went stale"
        assert all(list(m.joint_names) == [f"joint{k}" for k in range(1, 7)] for _t, m in robot.holds(t_off))
        assert not any(not m.points for _t, m in robot.arm_cmds), "an empty trajectory was sent"
        t_hold = robot.fault_hold(t_off)
        assert not robot.moves(t_hold + 0.05)
        assert robot.rejections().get("stale_joint_states", 0) > before
        robot.publish["joints"] = True
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume"

        # Joint states that arrive on time but were measured 2 s ago (a replayed bag): the same.
        robot.joint_stamp_offset_s = -2.0
        t_off = time.monotonic()
        robot.spin_for(1.5)
        assert robot.last_status().mode == "hold"
        t_hold = robot.fault_hold(t_off)
        assert not robot.moves(t_hold + 0.05)
        robot.joint_stamp_offset_s = 0.0
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume"

        # A camera stops: the same.
        robot.publish["wrist"] = False
        t_off = time.monotonic()
        robot.spin_for(1.5)
        assert robot.rejections().get("stale_images", 0) > 0
        t_hold = robot.fault_hold(t_off)
        assert not robot.moves(t_hold + 0.05)
        robot.publish["wrist"] = True
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume"

        # Camera frames that arrive on time but were taken 2 s ago (queued behind a starved
        # executor, a replayed bag): the same.
        robot.image_stamp_offset_s = -2.0
        before = robot.rejections().get("stale_images", 0)
        t_off = time.monotonic()
        robot.spin_for(1.5)
        assert robot.rejections().get("stale_images", 0) > before
        t_hold = robot.fault_hold(t_off)
        assert not robot.moves(t_hold + 0.05)
        robot.image_stamp_offset_s = 0.0
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume"

        # Outside the workspace (elbow folded: TCP behind the base, x < 0.10 m): every command
        # rejected, arm held.
        robot.q = robot.q.copy()
        robot.q[2] += 0.9
        before = robot.rejections().get("workspace", 0)
        t = time.monotonic()
        assert robot.spin_until(lambda: robot.rejections().get("workspace", 0) > before + 2, 60), robot.rejections()
        assert not robot.moves(t + 0.5)
        robot.q[2] -= 0.9

        # ~/stop holds until ~/resume.
        from std_srvs.srv import Trigger

        stop_cli = robot.node.create_client(Trigger, "/policy_node/stop")
        resume_cli = robot.node.create_client(Trigger, "/policy_node/resume")
        assert stop_cli.wait_for_service(timeout_sec=10)
        fut = stop_cli.call_async(Trigger.Request())
        assert robot.spin_until(fut.done, 10) and fut.result().success
        t = time.monotonic()
        robot.spin_for(1.0)
        assert not robot.moves(t + 0.2)
        assert robot.last_status().mode == "hold"
        fut = resume_cli.call_async(Trigger.Request())
        assert robot.spin_until(fut.done, 10) and fut.result().success
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60)

        assert proc.poll() is None, log.read_text()
        text = log.read_text()
        assert text.count("[stale_joint_states]") == 1, "a cause must be logged once, not per message"
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_malformed_sensor_messages_are_refused_counted_and_held_on(dev_bundle, ros_env, tmp_path):
    """A JointState with a NaN, a missing joint or too few positions, an image too short for its
    size or in an encoding the policy cannot read: each refused (counted under its cause), never
    used; the last good message goes stale and the arm holds; good messages resume motion."""
    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log)
    robot = FakeRobot()
    try:
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() > 0 or proc.poll() is not None, 180), log.read_text()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 5, 120), log.read_text()
        for source, kind, cause in (("joints", "nan", "non_finite"), ("joints", "names", "non_finite"),
                                    ("joints", "lengths", "non_finite"), ("images", "size", "stale_images"),
                                    ("images", "encoding", "stale_images")):
            before = robot.rejections().get(cause, 0)
            robot.corrupt[source] = kind
            t_bad = time.monotonic()
            robot.spin_for(1.5)
            assert robot.rejections().get(cause, 0) > before, (kind, robot.rejections())
            holds = robot.holds(t_bad)
            assert holds, f"{kind}: no hold while only malformed {source} arrive"
            assert not robot.moves(holds[0][0] + 0.05), f"{kind}: motion after the hold"
            robot.corrupt[source] = None
            t = time.monotonic()
            assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), f"{kind}: did not resume"
        assert proc.poll() is None, log.read_text()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_a_stale_object_pose_holds_while_the_write_steers_by_it(dev_bundle, ros_env, tmp_path):
    """Object poses with measurement stamps (tag_localizer): fresh ones drive the write; once the
    task's object was last measured longer ago than stale_objects_ms the arm holds (counted under
    stale_objects), and motion resumes when it is measured again."""
    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log, stale_objects_ms=1000.0)
    robot = FakeRobot(q=[HOME_Q[0] + 0.8, *HOME_Q[1:]])  # off home, outside S_B(g): the write engages
    robot.objects_measured_offset_s = -0.1
    try:
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() > 0 or proc.poll() is not None, 180), log.read_text()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 5, 120), log.read_text()
        assert any(s.mode == "causeway" for s in robot.statuses), sorted({(s.mode, s.phase) for s in robot.statuses})
        robot.objects_measured_offset_s = -3.0  # the bowl's tag not seen for 3 s
        t_bad = time.monotonic()
        assert robot.spin_until(lambda: robot.rejections().get("stale_objects", 0) > 0, 10), robot.rejections()
        holds = robot.holds(t_bad)
        assert holds, "no hold while the write's object is stale"
        robot.spin_for(1.0)
        assert not robot.moves(holds[0][0] + 0.05), "motion while the write's object is stale"
        robot.objects_measured_offset_s = -0.1
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume once the object was seen"
        assert proc.poll() is None, log.read_text()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_unknown_instruction_runs_bare_when_asked(dev_bundle, ros_env, tmp_path):
    """unknown_instruction:=bare (the sim, the islands study): unknown text runs the bare policy."""
    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log, unknown_instruction="bare", initial_instruction="'dance the tango'")
    robot = FakeRobot()
    try:
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 3 or proc.poll() is not None, 180), log.read_text()
        assert proc.poll() is None, log.read_text()
        s = robot.last_status()
        assert s.instruction == "dance the tango" and not s.instruction_known, s
        # it streams the bare policy's chunks (a loaded runner may hold between two of them with
        # bad_chunk "chunk ran out", so the mode is read over the run, not at its last status)
        modes = {st.mode for st in robot.statuses if st.instruction == "dance the tango"}
        assert "bare" in modes and "causeway" not in modes, modes
        assert "unknown_instruction" not in robot.rejections()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_nan_chunks_hold_the_arm_and_the_node_lives(dev_bundle, ros_env, tmp_path):
    bundle = tmp_path / "nan-bundle"
    shutil.copytree(dev_bundle, bundle)
    meta = yaml.safe_load((bundle / "causeway.yaml").read_text())
    meta["adapter"] = "support.nan_policy:nan_decoder"
    (bundle / "causeway.yaml").write_text(yaml.safe_dump(meta))
    log = tmp_path / "policy_node.log"
    proc = start_node(bundle, ros_env, log, initial_instruction="press the button")
    robot = FakeRobot()
    try:
        assert robot.spin_until(lambda: robot.rejections().get("bad_chunk", 0) >= 3 or proc.poll() is not None, 180), log.read_text()
        assert proc.poll() is None, log.read_text()
        assert not robot.moves(0), "a NaN chunk produced a motion command"
        assert robot.holds(), "no hold (one point at the measured joints) sent"
        assert "NaN" in log.read_text()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def _faulty_bundle(dev_bundle: Path, tmp_path: Path, adapter: str) -> Path:
    bundle = tmp_path / f"{adapter}-bundle"
    shutil.copytree(dev_bundle, bundle)
    meta = yaml.safe_load((bundle / "causeway.yaml").read_text())
    meta["adapter"] = f"support.nan_policy:{adapter}"
    (bundle / "causeway.yaml").write_text(yaml.safe_dump(meta))
    return bundle


def _outside_envelope(robot: FakeRobot) -> list[str]:
    """Motion commands whose first point moves a joint farther from the joints measured at receipt
    than safety.yaml's max_joint_step_rad (the envelope's bound on one command)."""
    import numpy as np

    from causeway_core.safety import SafetyConfig

    limit = SafetyConfig.load().max_joint_step_rad
    bad = []
    for (_, m), q in zip(robot.arm_cmds, robot.arm_q):
        step = float(np.max(np.abs(np.asarray(m.points[0].positions) - q)))
        if step > limit + 1e-9:
            bad.append(f"{step:.3f} rad")
    return bad


def test_a_decode_that_raises_holds_and_the_node_recovers(dev_bundle, ros_env, tmp_path):
    """The first decodes raise (a CUDA error, a bug): each one holds the arm (bad_chunk, counted,
    logged), nothing moves, the node lives; once decodes succeed, motion resumes."""
    from support.nan_policy import RAISES

    bundle = _faulty_bundle(dev_bundle, tmp_path, "raising_decoder")
    log = tmp_path / "policy_node.log"
    proc = start_node(bundle, ros_env, log, initial_instruction="press the button")
    robot = FakeRobot()
    try:
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 3 or proc.poll() is not None, 240), log.read_text()
        assert proc.poll() is None, log.read_text()
        assert robot.rejections().get("bad_chunk", 0) >= RAISES, robot.rejections()
        holds = robot.holds(0)
        assert holds and holds[0][0] < robot.moves(0)[0][0], "no hold before the first motion"
        assert log.read_text().count("injected decode failure") >= RAISES
        assert not _outside_envelope(robot)
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_a_decode_slower_than_its_chunk_holds_between_chunks_and_skips_late_actions(dev_bundle, ros_env, tmp_path):
    """Every decode takes longer than the chunk before it lasts: the chunk runs out, the arm holds
    (bad_chunk "chunk ran out"), the next chunk skips the actions whose time has passed, and no
    command leaves the envelope."""
    bundle = _faulty_bundle(dev_bundle, tmp_path, "slow_decoder")
    log = tmp_path / "policy_node.log"
    proc = start_node(bundle, ros_env, log, initial_instruction="press the button")
    robot = FakeRobot()
    try:
        assert robot.spin_until(lambda: (robot.rejections().get("bad_chunk", 0) >= 2 and len(robot.moves(0)) >= 3)
                                or proc.poll() is not None, 240), log.read_text()
        assert proc.poll() is None, log.read_text()
        assert "chunk ran out" in log.read_text()
        assert any(s.skipped_actions > 0 for s in robot.statuses), [s.skipped_actions for s in robot.statuses]
        assert not _outside_envelope(robot)
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_a_second_joint_state_publisher_or_commander_holds_until_it_leaves(dev_bundle, ros_env, tmp_path):
    """A second publisher appears on /joint_states (a joint_state_publisher GUI, a live replay), then
    another on the arm's command topic (a second commander): each holds the arm (competing_publisher,
    counted) with no motion while it is there, and motion resumes once it is gone."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log, initial_instruction="press the button")
    robot = FakeRobot()
    try:
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 3 or proc.poll() is not None, 180), log.read_text()
        for topic, kind in (("/joint_states", JointState), ("/xarm6_traj_controller/joint_trajectory", JointTrajectory)):
            before = robot.rejections().get("competing_publisher", 0)
            intruder = robot.node.create_publisher(kind, topic, qos_profile_sensor_data)
            t_in = time.monotonic()
            assert robot.spin_until(lambda: robot.rejections().get("competing_publisher", 0) > before, 10), \
                (topic, robot.rejections())
            assert robot.holds(t_in), f"{topic}: no hold"
            robot.spin_for(0.3)  # commands already in flight when the node saw the intruder
            t_held = time.monotonic()
            robot.spin_for(1.5)
            assert not robot.moves(t_held), f"{topic}: motion beside a second publisher"
            robot.node.destroy_publisher(intruder)
            t_out = time.monotonic()
            assert robot.spin_until(lambda: len(robot.moves(t_out)) >= 3, 60), f"{topic}: did not resume"
        assert "competing_publisher" in log.read_text() or "publishers on /joint_states" in log.read_text()
        assert proc.poll() is None, log.read_text()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_a_node_killed_mid_run_sends_nothing_and_restarts_idle(dev_bundle, ros_env, tmp_path):
    """SIGKILL mid-motion: no command after it; a restarted node (robot parameters: no initial
    instruction) holds nothing and moves nothing until an operator instructs it, then plans from
    the measured joints, inside the envelope."""
    import signal

    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log)
    robot = FakeRobot()
    second = None
    try:
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() > 0 or proc.poll() is not None, 180), log.read_text()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 5, 120), log.read_text()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        t_kill = time.monotonic()
        robot.spin_for(0.5)
        n_after_kill, n_status = len(robot.arm_cmds), len(robot.statuses)
        assert all(t <= t_kill + 0.2 for t, _ in robot.arm_cmds), "a command after the node was killed"
        log2 = tmp_path / "policy_node_restarted.log"
        second = start_node(dev_bundle, ros_env, log2)
        assert robot.spin_until(lambda: any(s.mode == "idle" for s in robot.statuses[n_status:])
                                or second.poll() is not None, 180), log2.read_text()
        robot.spin_for(2.0)
        assert len(robot.arm_cmds) == n_after_kill, "the restarted node commanded the arm before any instruction"
        t = time.monotonic()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 120), log2.read_text()
        assert not _outside_envelope(robot)
        assert second.poll() is None, log2.read_text()
    finally:
        robot.close()
        code = stop(second) if second is not None else 0
    assert code == 0, log2.read_text()[-3000:]


def test_a_stalled_or_restarted_sim_clock_sends_nothing_stale(dev_bundle, ros_env, tmp_path):
    """On sim time (use_sim_time, as under sim_node): a frozen sim — no /clock, no joints, no
    frames — gets no command at all while frozen, and motion resumes when it runs again. A sim
    restarted at t = 0 (the clock jumps back 100 s, the node's last inputs are stamped 100 s in its
    future) does not stop the node: it moves again on the restarted sim's inputs, inside the envelope."""
    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log, use_sim_time="true")
    robot = FakeRobot(sim_clock=True)
    try:
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() > 0 or proc.poll() is not None, 180), log.read_text()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 5, 120), log.read_text()
        robot.clock_running = False
        robot.spin_for(0.5)  # what was already on the wire arrives
        n = len(robot.arm_cmds)
        robot.spin_for(3.0)
        assert len(robot.arm_cmds) == n, "a command while the sim clock was stalled"
        robot.clock_running = True
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume after the stall"
        robot.sim_time = 0.0  # the sim restarted
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 5, 60), "did not move again on the restarted clock"
        assert robot.spin_until(lambda: robot.last_status().stamp.sec < 60, 10), "the node's status is not on the restarted clock"
        assert not _outside_envelope(robot)
        assert proc.poll() is None, log.read_text()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]


def test_a_driver_fault_on_diagnostics_holds_until_the_driver_is_ok(dev_bundle, ros_env, tmp_path):
    """The own xArm driver reports a latched fault on /diagnostics: the policy node holds the arm
    (cause driver_fault, counted) and decodes nothing until the driver's status is OK again (the
    operator's `causeway arm enable`); another node's diagnostics change nothing."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    log = tmp_path / "policy_node.log"
    proc = start_node(dev_bundle, ros_env, log, initial_instruction="'put the bowl on the plate'")
    robot = FakeRobot()
    diag = robot.node.create_publisher(DiagnosticArray, "/diagnostics",
                                       QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def report(name: str, level: bytes, message: str) -> None:
        diag.publish(DiagnosticArray(status=[DiagnosticStatus(name=name, level=level, message=message)]))

    try:
        assert robot.spin_until(lambda: len(robot.moves(0)) >= 3 or proc.poll() is not None, 180), log.read_text()
        assert proc.poll() is None, log.read_text()
        report("some_camera: driver", DiagnosticStatus.ERROR, "not ours")  # another node's status
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 30), "another node's diagnostics held the arm"

        report("xarm_driver: arm", DiagnosticStatus.ERROR, "fault (tracking_error): joint1 tracking error 0.2 rad")
        t_fault = time.monotonic()
        robot.spin_for(1.5)
        assert robot.holds(t_fault - 0.1), "no hold on a driver fault"
        t_hold = robot.fault_hold(t_fault - 0.1)
        assert not robot.moves(t_hold + 0.05), "the policy node commanded motion during a driver fault"
        s = robot.last_status()
        assert s.mode == "hold" and robot.rejections().get("driver_fault", 0) > 0, s

        report("xarm_driver: arm", DiagnosticStatus.WARN, "motion disabled (inactive)")  # not yet enabled
        t = time.monotonic()
        robot.spin_for(1.0)
        assert not robot.moves(t), "moved while the driver's motion was disabled"

        report("xarm_driver: arm", DiagnosticStatus.OK, "enabled: servo mode")
        t = time.monotonic()
        assert robot.spin_until(lambda: len(robot.moves(t)) >= 3, 60), "did not resume after the driver was OK"
        assert "driver reports: fault (tracking_error)" in log.read_text()
    finally:
        robot.close()
        code = stop(proc)
    assert code == 0, log.read_text()[-3000:]
