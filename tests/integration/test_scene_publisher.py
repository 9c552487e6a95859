"""scene_publisher and ``causeway scene teach`` over real DDS, as separate processes.

The publisher's poses reach a subscriber that starts after it (latched) and keep coming with fresh
stamps (periodic); a bad scene file stops it at start with the object named. Teaching: the sim's
arm is driven so its TCP is 8 cm above the bowl, and ``causeway scene teach bowl`` writes that
position (FK of the measured joints), keeping the file's other objects."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from support.ros_process import spin_until, stop
import yaml

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"
SCENE_PUBLISHER = INSTALL / "causeway_ros" / "lib" / "causeway_ros" / "scene_publisher"
SIM_NODE = INSTALL / "sim_bridge" / "lib" / "sim_bridge" / "sim_node"

pytestmark = [pytest.mark.ros]

SCENE = {"frame_id": "link_base", "objects": {
    "bowl": {"position": [0.41, 0.12, 0.022], "orientation": [0.0, 0.0, 0.0, 1.0]},
    "plate": {"position": [0.27, 0.29, 0.012], "orientation": [0.0, 0.0, 0.7071068, 0.7071068]},
    "button": {"position": [0.28, -0.115, 0.05], "orientation": [0.0, 0.0, 0.0, 1.0]},
}}


def test_scene_publisher_latches_and_republishes_the_file(ros_env, ros_client, tmp_path):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from causeway_msgs.msg import ObjectPoses

    assert SCENE_PUBLISHER.exists(), f"{SCENE_PUBLISHER} not installed (scripts/build_ws.sh)"
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(SCENE, sort_keys=False))
    log = open(tmp_path / "scene_publisher.log", "w")
    proc = subprocess.Popen([str(SCENE_PUBLISHER), "--ros-args", "-p", f"scene_file:={scene}", "-p", "rate_hz:=5.0"],
                            env=ros_env, stdout=log, stderr=subprocess.STDOUT)
    node, executor = ros_client
    try:
        # The policy node's subscription (reliable, volatile, depth 10) sees the periodic messages.
        live: list[tuple[float, ObjectPoses]] = []
        node.create_subscription(ObjectPoses, "/causeway/objects", lambda m: live.append((time.monotonic(), m)), 10)
        assert spin_until(executor, lambda: len(live) >= 6, 30), (tmp_path / "scene_publisher.log").read_text()
        msg = live[-1][1]
        assert list(msg.names) == ["bowl", "plate", "button"]
        by_name = dict(zip(msg.names, msg.poses))
        p, q = by_name["plate"].position, by_name["plate"].orientation
        np.testing.assert_allclose([p.x, p.y, p.z], [0.27, 0.29, 0.012])
        np.testing.assert_allclose([q.x, q.y, q.z, q.w], [0, 0, 0.7071068, 0.7071068], atol=1e-6)
        stamps = [m.stamp.sec + 1e-9 * m.stamp.nanosec for _, m in live]
        assert stamps[0] > 0 and all(b > a for a, b in zip(stamps, stamps[1:])), stamps
        gaps = np.diff([t for t, _ in live[1:]])
        assert 0.1 < float(np.median(gaps)) < 0.4, gaps  # 5 Hz
        # A subscriber that starts later gets the poses at once (transient local), not at the next tick.
        late: list[ObjectPoses] = []
        node.create_subscription(ObjectPoses, "/causeway/objects", late.append,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert spin_until(executor, lambda: len(late) >= 1, 10)
        assert list(late[0].names) == ["bowl", "plate", "button"]
        assert proc.poll() is None
    finally:
        stop(proc)
        log.close()


@pytest.mark.parametrize("change, words", [
    ({"cup": {"position": [0.3, 0.0, 0.02], "orientation": [0, 0, 0, 1]}}, "unknown object 'cup'"),
    ({"bowl": {"position": [0.41, 0.12, 0.022], "orientation": [0, 0, 0.5, 1.0]}}, "not a unit quaternion"),
    ({"bowl": {"position": [1.2, 0.12, 0.022], "orientation": [0, 0, 0, 1]}}, "outside the workspace"),
    ({"bowl": {"orientation": [0, 0, 0, 1]}}, "'bowl' misses position"),
])
def test_scene_publisher_refuses_a_bad_file_at_start(ros_env, tmp_path, change, words):
    data = yaml.safe_load(yaml.safe_dump(SCENE, sort_keys=False))
    data["objects"].update(change)
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(data, sort_keys=False))
    out = subprocess.run([str(SCENE_PUBLISHER), "--ros-args", "-p", f"scene_file:={scene}"], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out
    assert "scene_publisher: refusing to start" in out.stderr and words in out.stderr, out.stderr


@pytest.mark.sim
def test_the_sim_without_ground_truth_objects_takes_the_scene_publishers(ros_env, ros_client, tmp_path):
    """sim_node ground_truth_objects:=false publishes no /causeway/objects: with scene_publisher
    running, every message on the topic is the scene file's."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from causeway_msgs.msg import ObjectPoses

    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(SCENE, sort_keys=False))
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("sim_node", "scene_publisher")]
    procs = [subprocess.Popen([str(SIM_NODE), "--ros-args", "-p", "render:=false", "-p", "ground_truth_objects:=false"],
                              env=ros_env, stdout=logs[0], stderr=subprocess.STDOUT),
             subprocess.Popen([str(SCENE_PUBLISHER), "--ros-args", "-p", f"scene_file:={scene}", "-p", "rate_hz:=5.0"],
                              env=ros_env, stdout=logs[1], stderr=subprocess.STDOUT)]
    node, executor = ros_client
    try:
        joints, objects = [], []
        node.create_subscription(JointState, "/joint_states", joints.append, qos_profile_sensor_data)
        node.create_subscription(ObjectPoses, "/causeway/objects", objects.append, 10)
        assert spin_until(executor, lambda: len(joints) >= 150 and len(objects) >= 5, 60), \
            (tmp_path / "sim_node.log").read_text()  # 3 s of sim at 50 Hz: sim_node alone would have sent 30
        assert all(list(m.names) == ["bowl", "plate", "button"] for m in objects)
        assert all(m.poses[0].position.x == pytest.approx(0.41) for m in objects)
    finally:
        for proc in procs:
            stop(proc)
        for log in logs:
            log.close()


@pytest.mark.sim
def test_scene_teach_writes_the_tcp_position_from_the_sim(ros_env, ros_client, tmp_path):
    from builtin_interfaces.msg import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.scene import load_scene
    from causeway_msgs.msg import ObjectPoses

    assert SIM_NODE.exists(), f"{SIM_NODE} not installed (make setup)"
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(SCENE, sort_keys=False))
    log = open(tmp_path / "sim_node.log", "w")
    sim = subprocess.Popen([str(SIM_NODE), "--ros-args", "-p", "task:=plate", "-p", "init_index:=2",
                            "-p", "render:=false"], env=ros_env, stdout=log, stderr=subprocess.STDOUT)
    node, executor = ros_client
    try:
        joints, objects = [], []
        node.create_subscription(JointState, "/joint_states", joints.append, qos_profile_sensor_data)
        node.create_subscription(ObjectPoses, "/causeway/objects", objects.append, 10)
        arm = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory",
                                    QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        assert spin_until(executor, lambda: len(joints) > 5 and objects and arm.get_subscription_count() > 0, 60), \
            (tmp_path / "sim_node.log").read_text()
        bowl = dict(zip(objects[-1].names, objects[-1].poses))["bowl"].position
        bowl = np.array([bowl.x, bowl.y, bowl.z])
        kin = XArm6Kinematics()
        q0 = np.array(joints[-1].position[:6])
        _, R0 = kin.fk(q0)
        target = bowl + np.array([0.0, 0.0, 0.08])  # the TCP 8 cm above the bowl's centre
        ik = kin.ik(target, R0, q0)
        assert ik.converged
        msg = JointTrajectory(joint_names=list(joints[-1].name[:6]))
        msg.points = [JointTrajectoryPoint(positions=[float(x) for x in ik.q], time_from_start=Duration(sec=3))]
        arm.publish(msg)

        def settled():
            q = np.array(joints[-1].position[:6])
            return np.max(np.abs(q - ik.q)) < 2e-3 and np.max(np.abs(joints[-1].velocity[:6])) < 1e-3

        assert spin_until(executor, settled, 60), f"arm at {joints[-1].position[:6]}, wanted {ik.q}"
        q_meas = np.array(joints[-1].position[:6])

        out = subprocess.run([sys.executable, "-m", "causeway_core.cli", "scene", "teach", "bowl", "--file", str(scene)],
                             env=ros_env, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "bowl: position" in out.stdout
        taught = load_scene(scene)
        p = taught.objects["bowl"].position
        assert np.linalg.norm(p - kin.fk(q_meas)[0]) < 1e-3, (p, kin.fk(q_meas)[0])  # FK of the measured joints
        assert np.linalg.norm(p - target) < 5e-3, (p, target)  # where the TCP was put
        assert list(taught.objects) == ["bowl", "plate", "button"]  # the others kept, in order
        for name in ("plate", "button"):
            np.testing.assert_allclose(taught.objects[name].position, SCENE["objects"][name]["position"])
        np.testing.assert_allclose(taught.objects["bowl"].orientation, [0, 0, 0, 1])

        out = subprocess.run([sys.executable, "-m", "causeway_core.cli", "scene", "teach", "cup", "--file", str(scene)],
                             env=ros_env, capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and "unknown object 'cup'" in out.stderr, out
    finally:
        stop(sim)
        log.close()


@pytest.mark.models
@pytest.mark.slow  # the policy node loads a bundle (~30-90 s on 2 shared cores)
def test_the_policy_node_holds_without_object_poses_and_moves_with_the_scene_publisher(dev_bundle, ros_env, tmp_path):
    """The robot as robot.launch.py started it before: nothing publishes /causeway/objects, so the
    policy node holds (missing_objects) after an instruction; with scene_publisher it streams."""
    import os

    from support.fake_robot import FakeRobot

    policy_log = open(tmp_path / "policy_node.log", "w")
    env = dict(ros_env, PYTHONPATH=f"{REPO / 'tests'}{os.pathsep}{ros_env.get('PYTHONPATH', '')}")
    policy = subprocess.Popen([str(INSTALL / "causeway_ros" / "lib" / "causeway_ros" / "policy_node"), "--ros-args",
                               "--params-file", str(REPO / "hardware_config" / "config" / "policy_node.yaml"),
                               "-p", f"policy:={dev_bundle}", "-p", "device:=cpu"],
                              env=env, stdout=policy_log, stderr=subprocess.STDOUT)
    robot = FakeRobot()
    robot.publish["objects"] = False
    publisher = None
    try:
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() > 0 or policy.poll() is not None,
                                180), (tmp_path / "policy_node.log").read_text()
        assert policy.poll() is None, (tmp_path / "policy_node.log").read_text()
        robot.instruct("put the bowl on the plate")
        assert robot.spin_until(lambda: robot.rejections().get("missing_objects", 0) >= 5, 60), robot.rejections()
        assert not robot.moves(0)
        scene = tmp_path / "scene.yaml"
        scene.write_text(yaml.safe_dump(SCENE, sort_keys=False))
        t_start = time.monotonic()
        publisher = subprocess.Popen([str(SCENE_PUBLISHER), "--ros-args", "-p", f"scene_file:={scene}"],
                                     env=ros_env, stdout=open(tmp_path / "scene_publisher.log", "w"),
                                     stderr=subprocess.STDOUT)
        assert robot.spin_until(lambda: len(robot.moves(t_start)) >= 5, 120), \
            (robot.rejections(), (tmp_path / "policy_node.log").read_text()[-2000:])
        held = robot.rejections().get("missing_objects", 0)
        robot.spin_for(1.0)
        assert robot.rejections().get("missing_objects", 0) == held  # no more holds for want of poses
        assert robot.last_status().target_task == "plate"
    finally:
        robot.close()
        if publisher is not None:
            stop(publisher)
        stop(policy)
        policy_log.close()
