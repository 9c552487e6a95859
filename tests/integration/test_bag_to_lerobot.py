"""``causeway bag to-lerobot``: runs recorded as the stack records them → a LeRobotDataset that
LeRobot's own loader reads, and that bundles like a ``causeway collect`` dataset.

The runs are the sim's scripted expert on the button task, the three episodes ``causeway collect``
makes (init states 0-2, seed 0), written by the recorder's BagWriter with the hardware topics
(/joint_states, both cameras, /causeway/objects, the gripper controller's command, the
instruction) at the 10 Hz policy rate, after a second of idle arm before the instruction. The
converted dataset carries the recorded joints, FK of them as the EE pose, and the executed TCP
motion as the action; its T* is made from the same demonstration step as the collected dataset's,
with the same gripper state, within 0.5 mm (the collected ee_pose lags the joints by one physics
step, test_demos_joints_only.py). And a bag the recorder itself wrote of a live sim_node run
converts (the recorder's topics, QoS and schemas as they come)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.sim, pytest.mark.models]
pytest.importorskip("mujoco")
pytest.importorskip("lerobot.datasets.lerobot_dataset")

RELIABLE = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
             "deadline": {"sec": 0, "nsec": 0}, "lifespan": {"sec": 0, "nsec": 0},
             "liveliness": "automatic", "liveliness_lease_duration": {"sec": 0, "nsec": 0},
             "avoid_ros_namespace_conventions": False}]
PERIOD_NS = 100_000_000


def _stamp(t_ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def record_expert_run(bag_dir: Path, init_index: int, idle_ticks: int = 10) -> dict:
    """One button episode of the scripted expert (as collect runs it) recorded into a bag."""
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Pose
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from causeway_msgs.msg import ObjectPoses
    from causeway_ros.bag.writer import BagWriter, TopicInfo
    from sim_bridge.collect import episode_expert, executed_action, instruction_of
    from sim_bridge.tasks import SIM_TASKS
    from sim_bridge.world import SimWorld

    writer = BagWriter(bag_dir)
    for name, kind in (("/joint_states", "sensor_msgs/msg/JointState"), ("/causeway/objects", "causeway_msgs/msg/ObjectPoses"),
                       ("/causeway/instruction", "std_msgs/msg/String"),
                       ("/xarm_gripper_traj_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory"),
                       ("/camera/front/image_raw", "sensor_msgs/msg/Image"), ("/camera/wrist/image_raw", "sensor_msgs/msg/Image")):
        writer.add_topic(TopicInfo(name, kind, RELIABLE))
    world = SimWorld(render=True)
    joints, commands = [], []

    def write_obs(t: int, obs: dict) -> None:
        js = JointState(name=["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "drive_joint"],
                        position=[float(x) for x in obs["joint_positions"][:6]] + [0.85 * float(obs["gripper"])])
        js.header.stamp = _stamp(t)
        writer.write("/joint_states", serialize_message(js), t)
        objs = ObjectPoses(stamp=_stamp(t))
        for name, (p, q) in obs["objects"].items():
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = (float(v) for v in p)
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
            objs.names.append(name)
            objs.poses.append(pose)
        writer.write("/causeway/objects", serialize_message(objs), t)
        for cam in ("front", "wrist"):
            img = obs["images"][cam]
            msg = Image(height=img.shape[0], width=img.shape[1], encoding="rgb8", step=img.shape[1] * 3,
                        data=img.tobytes())
            msg.header.stamp = _stamp(t)
            writer.write(f"/camera/{cam}/image_raw", serialize_message(msg), t)
        joints.append(np.asarray(obs["joint_positions"][:6], float))

    try:
        obs = world.reset("button", init_index, 0)
        t = 7 * 10**9
        for _ in range(idle_ticks):  # the arm before the instruction: not part of the demonstration
            write_obs(t, obs)
            t += PERIOD_NS
        joints.clear()
        writer.write("/causeway/instruction", serialize_message(String(data=instruction_of("button"))), t - 1)
        rng = np.random.default_rng([0, SIM_TASKS.index("button"), init_index + 1])  # collect's episode rng
        expert, _ = episode_expert(None, rng, None)
        expert.reset("button")
        for _ in range(200):
            action = expert.act(world)
            write_obs(t, obs)
            cmd = JointTrajectory(joint_names=["drive_joint"], points=[JointTrajectoryPoint(
                positions=[0.85 * float(action[6])], time_from_start=Duration(nanosec=PERIOD_NS))])
            writer.write("/xarm_gripper_traj_controller/joint_trajectory", serialize_message(cmd), t + 1)
            commands.append(float(action[6]))
            obs = world.step(executed_action(action, 0.0, rng))
            t += PERIOD_NS
            if expert.phase == "DONE":
                break
        write_obs(t, obs)  # the state after the last action
        assert world.success("button")
    finally:
        world.close()
        writer.close()
    return {"joints": np.stack(joints), "commands": np.array(commands)}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("bag_to_lerobot")
    runs = []
    for i in range(3):
        run = root / f"run{i}"
        runs.append((run, record_expert_run(run / "bag", i)))
    return root, runs


def test_runs_convert_to_a_dataset_lerobot_reads(recorded):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from causeway_core.geometry import matrix_from_quat_xyzw, so3_log
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_ros.bag_cli import main_bag

    root, runs = recorded
    out = root / "dataset"
    assert main_bag(["to-lerobot", *(str(r) for r, _ in runs), "--out", str(out), "--images",
                     "--repo-id", "test/recorded"]) == 0
    ds = LeRobotDataset("test/recorded", root=out)
    assert ds.num_episodes == 3 and set(ds.meta.tasks.index) == {"press the button"}
    kin = XArm6Kinematics()
    first = 0
    for ep, (_, truth) in enumerate(runs):
        n = len(truth["commands"])  # frames: one per expert action (the last state has no action)
        items = [ds[first + k] for k in range(n)]
        first += n
        assert all(int(it["episode_index"]) == ep for it in items)
        state = np.stack([it["observation.state"].numpy() for it in items]).astype(float)
        ee = np.stack([it["observation.ee_pose"].numpy() for it in items]).astype(float)
        action = np.stack([it["action"].numpy() for it in items]).astype(float)
        np.testing.assert_allclose(state[:, :6], truth["joints"][:n], atol=1e-6)
        np.testing.assert_allclose(action[:, 6], truth["commands"], atol=1e-6)
        fk = [kin.fk(q) for q in truth["joints"]]
        np.testing.assert_allclose(ee[:, :3], [p for p, _ in fk[:n]], atol=1e-6)
        for k in range(n):
            np.testing.assert_allclose(action[k, :3], fk[k + 1][0] - fk[k][0], atol=2e-6)
            np.testing.assert_allclose(action[k, 3:6], so3_log(fk[k + 1][1] @ fk[k][1].T), atol=2e-5)
            np.testing.assert_allclose(matrix_from_quat_xyzw(ee[k, 3:]), fk[k][1], atol=1e-5)
        assert items[0]["observation.images.front"].shape == (3, 224, 224)
        assert items[0]["observation.object_poses"].shape == (42,)
    assert ds.num_frames == first


def test_the_converted_dataset_bundles_like_the_collected_one(recorded, tmp_path):
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.demos import load_demonstrations
    from causeway_core.reentry import ReentryLibrary
    from causeway_core.tasks import load_task_library
    from causeway_ros.bag.to_lerobot import convert
    from sim_bridge.collect import main as collect

    root, runs = recorded
    converted = tmp_path / "converted"
    convert([r for r, _ in runs], converted, repo_id="test/converted", images=False)
    collected = tmp_path / "collected"
    assert collect(["--tasks", "button", "--episodes-per-task", "3", "--out", str(collected), "--no-render",
                    "--repo-id", "test/collected"]) == 0
    library, basin, schedule = load_task_library(), load_basin_config(), load_schedule_config()
    demos = {k: load_demonstrations(p, library) for k, p in (("converted", converted), ("collected", collected))}
    assert [d.length for d in demos["converted"]] == [d.length for d in demos["collected"]]
    for a, b in zip(demos["converted"], demos["collected"]):
        np.testing.assert_allclose(a.gripper, b.gripper, atol=1e-6)
        np.testing.assert_allclose(a.gripper_cmd, b.gripper_cmd, atol=1e-6)
        assert np.abs(a.ee_pos - b.ee_pos).max() < 3e-4  # the collected ee_pose: one physics step behind
    t = {k: ReentryLibrary.from_demonstrations(v, library, basin, schedule)["button"].targets.targets["open"].to_dict()
         for k, v in demos.items()}
    for field in ("reference", "gripper_label", "source", "support", "n_demonstrations", "rule"):
        assert t["converted"][field] == t["collected"][field], field
    np.testing.assert_allclose(t["converted"]["offset_m"], t["collected"]["offset_m"], atol=5e-4)


def test_bad_runs_are_refused(recorded, tmp_path):
    from causeway_ros.bag_cli import main_bag

    root, runs = recorded
    assert main_bag(["to-lerobot", str(runs[0][0]), "--out", str(runs[0][0])]) == 2  # --out exists
    assert main_bag(["to-lerobot", str(tmp_path / "nothing"), "--out", str(tmp_path / "o1")]) == 2
    assert main_bag(["to-lerobot", str(runs[0][0]), "--out", str(tmp_path / "o2"), "--cameras", "side"]) == 2
    assert not (tmp_path / "o2").exists()


@pytest.mark.slow  # sim_node + recorder over DDS for a few seconds (~40 s on 2 shared cores)
def test_a_run_the_recorder_recorded_from_sim_node_converts(ros_env, tmp_path):
    """The recorder's own bag of a live sim_node run, driven like a teleoperator (an instruction,
    then joint1 +0.3 rad over 2 s and a half-closed gripper), converts to one episode LeRobot reads."""
    import signal
    import subprocess
    import sys
    import time

    import rclpy
    import rclpy.executors
    from builtin_interfaces.msg import Duration
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from causeway_ros.bag_cli import main_bag

    repo = Path(__file__).resolve().parents[2]
    sim_exe = repo / "ros2_ws" / "install" / "sim_bridge" / "lib" / "sim_bridge" / "sim_node"
    run = tmp_path / "run"
    recorder = subprocess.Popen([sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(run / "bag")],
                                env=ros_env, stdout=open(tmp_path / "recorder.log", "w"), stderr=subprocess.STDOUT)
    sim = subprocess.Popen([str(sim_exe), "--ros-args", "-p", "task:=plate", "-p", "init_index:=1"],
                           env=ros_env, stdout=open(tmp_path / "sim_node.log", "w"), stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("teleop", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

    def spin_until(pred, timeout):
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)
            if pred():
                return True
        return False

    try:
        joints = []
        node.create_subscription(JointState, "/joint_states", joints.append, qos_profile_sensor_data)
        instr = node.create_publisher(String, "/causeway/instruction", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        arm = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", reliable)
        grip = node.create_publisher(JointTrajectory, "/xarm_gripper_traj_controller/joint_trajectory", reliable)
        assert spin_until(lambda: len(joints) > 5 and instr.get_subscription_count() > 0
                          and arm.get_subscription_count() >= 2 and grip.get_subscription_count() >= 2, 90), \
            (tmp_path / "sim_node.log").read_text() + (tmp_path / "recorder.log").read_text()
        spin_until(lambda: False, 1.0)  # a second of arm before the instruction: not in the episode
        q0 = np.array(joints[-1].position[:6])
        instr.publish(String(data="put the bowl on the plate"))
        spin_until(lambda: False, 0.3)
        target = q0.copy()
        target[0] += 0.3
        arm.publish(JointTrajectory(joint_names=[f"joint{i}" for i in range(1, 7)], points=[
            JointTrajectoryPoint(positions=[float(x) for x in target], time_from_start=Duration(sec=2))]))
        grip.publish(JointTrajectory(joint_names=["drive_joint"], points=[
            JointTrajectoryPoint(positions=[0.425], time_from_start=Duration(sec=1))]))
        spin_until(lambda: False, 3.5)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        for proc in (sim, recorder):
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
    assert recorder.returncode == 0, (tmp_path / "recorder.log").read_text()
    out = tmp_path / "dataset"
    assert main_bag(["to-lerobot", str(run), "--out", str(out), "--images", "--repo-id", "test/live"]) == 0
    ds = LeRobotDataset("test/live", root=out)
    assert ds.num_episodes == 1 and set(ds.meta.tasks.index) == {"put the bowl on the plate"}
    assert 25 <= ds.num_frames <= 45, ds.num_frames  # ~3.8 s at 10 Hz (sim time ~ wall time)
    state = np.stack([ds[i]["observation.state"].numpy() for i in range(ds.num_frames)])
    action = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    assert abs(state[0, 0] - q0[0]) < 0.02 and abs(state[-1, 0] - (q0[0] + 0.3)) < 0.02  # joint1 swept 0.3 rad
    assert np.allclose(action[-5:, 6], 0.5, atol=1e-3)  # the gripper command: 0.425 rad = closure 0.5
    assert 0.0 < np.linalg.norm(action[:, :3], axis=1).max() < 0.05  # TCP motion per tick, m
    assert ds[0]["observation.images.front"].shape == (3, 224, 224)
    assert ds[0]["observation.object_poses"].shape == (42,)
