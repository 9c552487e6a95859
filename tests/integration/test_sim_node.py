"""sim_node (the MuJoCo twin on the hardware topics, DESIGN.md §4) from a separate process over
real DDS: trajectories are followed, images
arrive at the configured rate, the reset service works, the clock only moves forward."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from support.ros_process import spin_until, stop

REPO = Path(__file__).resolve().parents[2]
SIM_NODE = REPO / "ros2_ws" / "install" / "sim_bridge" / "lib" / "sim_bridge" / "sim_node"

pytestmark = [pytest.mark.ros, pytest.mark.sim]


@pytest.fixture
def sim_node(ros_env, tmp_path):
    assert SIM_NODE.exists(), f"{SIM_NODE} not installed (make setup)"
    log = open(tmp_path / "sim_node.log", "w")
    proc = subprocess.Popen(
        [str(SIM_NODE), "--ros-args", "-p", "task:=plate", "-p", "init_index:=1", "-p", "camera_rate_hz:=5.0"],
        env=ros_env, stdout=log, stderr=subprocess.STDOUT,
    )
    yield proc
    stop(proc)
    log.close()


def test_sim_node_follows_trajectory_images_and_reset(sim_node, tmp_path):
    import rclpy
    import rclpy.executors
    from builtin_interfaces.msg import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from causeway_msgs.msg import ObjectPoses
    from causeway_msgs.srv import ResetSim

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_sim_client", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    joints, images, clocks, objects, statuses = [], [], [], [], []
    node.create_subscription(JointState, "/joint_states", joints.append, qos_profile_sensor_data)
    node.create_subscription(Image, "/camera/front/image_raw", lambda m: images.append((time.monotonic(), m)),
                             qos_profile_sensor_data)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec + 1e-9 * m.clock.nanosec), 10)
    node.create_subscription(ObjectPoses, "/causeway/objects", objects.append, 10)
    node.create_subscription(String, "/sim/task_status", lambda m: statuses.append(json.loads(m.data)),
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    arm = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    reset = node.create_client(ResetSim, "/sim_node/reset")
    try:
        assert spin_until(executor, lambda: len(joints) > 5 and len(images) >= 2, 60), \
            (tmp_path / "sim_node.log").read_text()
        names = list(joints[-1].name)
        assert names == ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "drive_joint"]
        q0 = np.array(joints[-1].position[:6])
        img = images[-1][1]
        assert (img.width, img.height, img.encoding) == (224, 224, "rgb8") and len(img.data) == 224 * 224 * 3
        assert sorted(objects[-1].names) == sorted(["button", "bowl", "plate", "shelf", "corn", "drawer"])

        # A one-point trajectory: joint1 +0.3 rad in 1.5 s (sim time), like ros2_control's JTC.
        target = q0.copy()
        target[0] += 0.3
        msg = JointTrajectory(joint_names=names[:6])
        msg.points = [JointTrajectoryPoint(positions=[float(x) for x in target], time_from_start=Duration(sec=1, nanosec=500_000_000))]
        assert spin_until(executor, lambda: arm.get_subscription_count() > 0, 10)
        arm.publish(msg)
        t_cmd = clocks[-1]
        mid = []
        def reached():
            q = np.array(joints[-1].position[:6])
            if clocks[-1] - t_cmd < 0.75:
                mid.append(q[0])
            return abs(q[0] - target[0]) < 0.01 and clocks[-1] - t_cmd > 1.6
        assert spin_until(executor, reached, 60), f"joint1 at {joints[-1].position[0]}, wanted {target[0]}"
        assert any(q0[0] + 0.03 < v < target[0] - 0.03 for v in mid), "no interpolated intermediate positions"
        assert np.max(np.abs(np.array(joints[-1].position[1:6]) - q0[1:6])) < 0.01

        # Images at the configured 5 Hz (sim time): count frames over a stretch of sim clock.
        n0, c0 = len(images), clocks[-1]
        assert spin_until(executor, lambda: clocks[-1] - c0 >= 2.0, 60)
        rate = (len(images) - n0) / (clocks[-1] - c0)
        assert 3.5 <= rate <= 6.5, f"front camera at {rate:.2f} Hz of sim time, configured 5"

        # Reset: a different layout; the arm back at home; the clock does not go back.
        assert reset.wait_for_service(timeout_sec=10)
        before = clocks[-1]
        bowl_before = dict(zip(objects[-1].names, objects[-1].poses))["bowl"].position
        fut = reset.call_async(ResetSim.Request(task="corn", init_index=5, seed=3))
        assert spin_until(executor, fut.done, 30)
        assert fut.result().success, fut.result().message
        assert spin_until(executor, lambda: statuses and statuses[-1]["task"] == "corn", 30)
        assert spin_until(executor, lambda: abs(joints[-1].position[0] - q0[0]) < 0.01, 30)
        bowl_after = dict(zip(objects[-1].names, objects[-1].poses))["bowl"].position
        assert abs(bowl_after.x - bowl_before.x) + abs(bowl_after.y - bowl_before.y) > 1e-4
        assert min(np.diff(clocks)) >= 0 and clocks[-1] > before
        assert statuses[-1]["success"] == {"button": False, "plate": False, "shelf": False, "corn": False}

    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_sim_node_follows_jtc_rules_and_a_hold_stops_the_arm(sim_node, tmp_path):
    """Issue 27: what Jazzy's JointTrajectoryController does with each message, seen in the arm's
    motion: an empty, a partial and a foreign-joint trajectory are rejected and the motion in
    progress goes on; the policy node's hold (one point at the measured joints) stops the arm."""
    import rclpy
    import rclpy.executors
    from builtin_interfaces.msg import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from causeway_ros.ros_conversions import ARM_JOINTS, hold_trajectory

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_sim_jtc", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    joints, clocks, statuses = [], [], []
    node.create_subscription(JointState, "/joint_states", joints.append, qos_profile_sensor_data)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec + 1e-9 * m.clock.nanosec), 10)
    node.create_subscription(String, "/sim/task_status", lambda m: statuses.append(json.loads(m.data)),
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    arm = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))

    def traj(names, positions, seconds):
        msg = JointTrajectory(joint_names=list(names))
        if positions is not None:
            msg.points = [JointTrajectoryPoint(positions=[float(x) for x in positions],
                                               time_from_start=Duration(sec=int(seconds),
                                                                        nanosec=int(seconds % 1 * 1e9)))]
        return msg

    def q():
        return np.array(joints[-1].position[:6])

    def sim_wait(seconds):
        t0 = clocks[-1]
        assert spin_until(executor, lambda: clocks[-1] - t0 >= seconds, 60)

    try:
        assert spin_until(executor, lambda: len(joints) > 5 and clocks, 60), (tmp_path / "sim_node.log").read_text()
        assert spin_until(executor, lambda: arm.get_subscription_count() > 0, 10)
        q0 = q()
        target = q0 + np.r_[0.6, 0, 0, 0, 0, 0]
        arm.publish(traj(ARM_JOINTS, target, 3.0))  # 0.2 rad/s on joint1
        sim_wait(0.5)
        arm.publish(traj(ARM_JOINTS, None, 0))  # empty
        arm.publish(traj(ARM_JOINTS[:1], q0[:1], 0.1))  # partial: joint1 back to the start
        arm.publish(traj([*ARM_JOINTS[:5], "joint7"], q0, 0.1))  # a joint the controller does not have
        sim_wait(1.0)
        q_hold = q()
        assert q_hold[0] - q0[0] > 0.22, f"joint1 moved {q_hold[0] - q0[0]:.3f} rad in 1.5 s: the motion was cut"
        arm.publish(hold_trajectory(q_hold, 0.1))
        sim_wait(1.5)
        v = np.array(joints[-1].velocity[:6])
        assert np.abs(v).max() < 0.01, f"arm still moving after the hold: {v}"
        assert np.abs(q() - q_hold).max() < 0.01, (q(), q_hold)
        assert q()[0] < target[0] - 0.2
        assert spin_until(executor, lambda: statuses and statuses[-1]["rejected_trajectories"]["arm"] == 3, 10), \
            statuses[-1:]
        assert "Empty trajectory received." in (tmp_path / "sim_node.log").read_text()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_sim_node_joint_states_are_reliable_like_joint_state_broadcaster(sim_node, tmp_path):
    """Issue 27: a default (reliable) subscriber — a user's node, most tools — receives the twin's
    /joint_states, and so does a best-effort one (the policy node's profile)."""
    import rclpy
    import rclpy.executors
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_sim_qos", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    reliable, best_effort = [], []
    node.create_subscription(JointState, "/joint_states", reliable.append, 10)  # rclpy's default: reliable
    node.create_subscription(JointState, "/joint_states", best_effort.append, qos_profile_sensor_data)
    try:
        assert spin_until(executor, lambda: len(reliable) >= 20 and len(best_effort) >= 20, 60), \
            (len(reliable), len(best_effort), (tmp_path / "sim_node.log").read_text())
        (info,) = [i for i in node.get_publishers_info_by_topic("/joint_states") if i.node_name == "sim_node"]
        assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert info.qos_profile.durability == DurabilityPolicy.VOLATILE
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
