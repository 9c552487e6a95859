"""tag_localizer over real DDS: the sim's tag stream in, /causeway/objects out, as on the robot.

sim_node runs without its ground-truth objects and publishes the front camera's localization
stream (/camera/front_hd, 1600 px, tags drawn); tag_localizer (separate process, the committed
tags.yaml and camera_calibration.yaml) publishes every object, each within 5 mm of the pose the sim
places it at (the same reset computed in-process), with measurement stamps on the sim clock.
The wrist camera (sim_node's wrist stream, 800 px): the objects in view while the arm moves,
posed through FK of /joint_states at each frame's stamp and the committed hand-eye calibration; and
``causeway calibrate hand-eye`` from a live stream while the arm is moved through its views.
Bad input: no camera_info means no poses (and a refusal in the log); a camera missing from the
calibration file stops the node at start with the reason."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from support.ros_process import running, spin_until

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"
TAG_LOCALIZER = INSTALL / "causeway_ros" / "lib" / "causeway_ros" / "tag_localizer"
SIM_NODE = INSTALL / "sim_bridge" / "lib" / "sim_bridge" / "sim_node"

pytestmark = [pytest.mark.ros]
STREAM = ["-p", "render:=false", "-p", "ground_truth_objects:=false", "-p", "tag_stream_rate_hz:=2.0"]


def sim_node(*params: str) -> list[str]:
    """sim_node without ground truth, publishing the 2 Hz localization stream."""
    return [str(SIM_NODE), "--ros-args", *STREAM, *params]


def localizer(*params: str) -> list[str]:
    """tag_localizer on that stream, on sim time."""
    return [str(TAG_LOCALIZER), "--ros-args", "-p", "image_topic:=/camera/front_hd/image_raw",
            "-p", "use_sim_time:=true", *params]


@pytest.mark.sim
def test_tag_localizer_publishes_the_sims_objects_from_its_tags(ros_env, ros_client, tmp_path):
    from causeway_msgs.msg import ObjectPoses
    from sim_bridge.world import SimWorld

    assert TAG_LOCALIZER.exists(), f"{TAG_LOCALIZER} not installed (make setup)"
    world = SimWorld(render=False)
    world.reset("plate", 3, 0)
    truth = world.object_poses()
    world.close()
    node, executor = ros_client
    with running({"sim_node": sim_node("-p", "task:=plate", "-p", "init_index:=3"), "tag_localizer": localizer()},
                 ros_env, tmp_path) as procs:
        got: list[ObjectPoses] = []
        node.create_subscription(ObjectPoses, "/causeway/objects", got.append, 10)
        assert spin_until(executor, lambda: got and len(got[-1].names) == 6, 90), \
            (tmp_path / "tag_localizer.log").read_text() + (tmp_path / "sim_node.log").read_text()
        msg = got[-1]
        assert sorted(msg.names) == sorted(truth)
        assert len(msg.measured) == len(msg.names)
        now = msg.stamp.sec + 1e-9 * msg.stamp.nanosec
        for name, pose, measured in zip(msg.names, msg.poses, msg.measured):
            p = np.array([pose.position.x, pose.position.y, pose.position.z])
            err = float(np.linalg.norm(p - truth[name][0]))
            assert err < 0.005, f"{name}: {1000 * err:.1f} mm from the sim's pose"
            q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
            assert q[0] == 0.0 and q[1] == 0.0 and abs(np.linalg.norm(q) - 1) < 1e-9  # upright: yaw only
            age = now - (measured.sec + 1e-9 * measured.nanosec)
            assert 0.0 <= age < 1.5, f"{name} measured {age:.2f} s before the message (2 Hz stream)"
        assert all(proc.poll() is None for proc in procs.values())


@pytest.mark.sim
def test_without_camera_info_the_localizer_publishes_nothing(ros_env, ros_client, tmp_path):
    """The image stream runs but its camera_info is remapped away: no pose is guessed."""
    from causeway_msgs.msg import ObjectPoses
    from sensor_msgs.msg import Image

    node, executor = ros_client
    with running({"sim_node": sim_node(), "tag_localizer": localizer("-p", "camera_info_topic:=/nobody/camera_info")},
                 ros_env, tmp_path):
        images, objects = [], []
        node.create_subscription(Image, "/camera/front_hd/image_raw", images.append, 1)
        node.create_subscription(ObjectPoses, "/causeway/objects", objects.append, 10)
        assert spin_until(executor, lambda: len(images) >= 4, 90), (tmp_path / "sim_node.log").read_text()
        # the localizer sees frames too (its subscription may match after the test's): it refuses them
        log = tmp_path / "tag_localizer.log"
        assert spin_until(executor, lambda: "[no_camera_info]" in log.read_text(), 60), log.read_text()
        spin_until(executor, lambda: False, 2.0)
        assert objects == []


@pytest.mark.sim
def test_intrinsics_from_the_calibration_file_are_served_and_used(ros_env, ros_client, tmp_path):
    """camera_info_source:=file (a camera without camera_info): the file's intrinsics, served on the
    camera_info topic with each frame's stamp, and the objects localized with them."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo

    from causeway_core.camera_calibration import load_camera_calibration
    from causeway_msgs.msg import ObjectPoses

    front = load_camera_calibration()["front"]
    node, executor = ros_client
    with running({"sim_node": sim_node(), "tag_localizer": localizer("-p", "camera_info_topic:=/served/camera_info",
                                                                     "-p", "camera_info_source:=file")},
                 ros_env, tmp_path):
        infos, objects = [], []
        node.create_subscription(CameraInfo, "/served/camera_info", infos.append, qos_profile_sensor_data)
        node.create_subscription(ObjectPoses, "/causeway/objects", objects.append, 10)
        assert spin_until(executor, lambda: infos and objects and len(objects[-1].names) == 6, 90), \
            (tmp_path / "tag_localizer.log").read_text()
        assert (infos[-1].width, infos[-1].height) == (front.width, front.height)
        np.testing.assert_allclose(np.reshape(infos[-1].k, (3, 3)), front.K)
        assert infos[-1].header.stamp.sec + infos[-1].header.stamp.nanosec > 0  # the frame's stamp


@pytest.mark.sim
def test_calibrate_extrinsics_from_a_live_stream_writes_the_cameras_pose(ros_env, tmp_path):
    """``causeway calibrate extrinsics`` as on the robot — frames and camera_info from topics (the
    sim's stream) — writes a pose within 3 mm / 0.2 deg of the MuJoCo camera's."""
    import math
    import sys

    from causeway_core.camera_calibration import load_camera_calibration
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    world.reset("button", 0, 0)
    truth = world.camera_pose("front")
    world.close()
    out_file = tmp_path / "camera_calibration.yaml"
    with running({"sim_node": sim_node()}, ros_env, tmp_path):
        causeway = str(Path(sys.executable).parent / "causeway")
        out = subprocess.run([causeway, "calibrate", "extrinsics", "--image-topic", "/camera/front_hd/image_raw",
                              "--frames", "3", "--timeout", "90", "--file", str(out_file)],
                             env=ros_env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stdout + out.stderr
    front = load_camera_calibration(out_file)["front"]
    d = np.linalg.inv(truth) @ front.pose
    assert np.linalg.norm(d[:3, 3]) < 0.003, d[:3, 3]
    assert math.degrees(math.acos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))) < 0.2
    assert (front.width, front.height) == (1600, 1600) and "/camera/front_hd/image_raw" in out_file.read_text()


WRIST_STREAM = ["-p", "tag_stream_camera:=wrist", "-p", "tag_stream_size:=800", "-p", "tag_stream_rate_hz:=5.0"]


def _arm_publisher(node, executor):
    """A publisher to the sim's arm controller, once the sim has matched it (a trajectory sent
    before discovery completes is lost: the topic is volatile)."""
    from trajectory_msgs.msg import JointTrajectory

    pub = node.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", 10)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 30), "sim_node's arm controller not found"
    return pub


def _move_arm(pub, q, seconds: float):
    """One JointTrajectory to the sim's arm controller: reach ``q`` in ``seconds``."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    point = JointTrajectoryPoint(positions=[float(v) for v in q],
                                 time_from_start=Duration(sec=int(seconds), nanosec=int(seconds % 1 * 1e9)))
    pub.publish(JointTrajectory(joint_names=[f"joint{k}" for k in range(1, 7)], points=[point]))


def _view_joints(views):
    """The twin's home joints and the joints of each view (calibrate_cli.view_joints)."""
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_ros.calibrate_cli import view_joints
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    world.reset("button", 0, 0)
    q_home = world.arm_q()
    world.close()
    return q_home, view_joints(XArm6Kinematics(), q_home, views)


@pytest.mark.sim
def test_the_wrist_camera_localizes_the_objects_while_the_arm_moves(ros_env, ros_client, tmp_path):
    """From home the wrist sees button, bowl, plate and corn; the arm then rises to an overview
    (the camera moves 0.15 m and turns) and the shelf comes into view. Every pose published,
    during the move too, is within 15 mm of the sim's (issue 30's target): a frame posed by
    joints of another moment would put the objects centimetres off."""
    from causeway_msgs.msg import ObjectPoses
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    world.reset("button", 0, 0)
    truth = world.object_poses()
    world.close()
    _home, (overview,) = _view_joints([((0.40, 0.0, 0.45), 0.0)])
    node, executor = ros_client
    with running({"sim_node": sim_node(*WRIST_STREAM),
                  "tag_localizer": [str(TAG_LOCALIZER), "--ros-args", "-p", "camera:=wrist", "-p",
                                    "image_topic:=/camera/wrist_hd/image_raw", "-p", "use_sim_time:=true"]},
                 ros_env, tmp_path) as procs:
        got: list[ObjectPoses] = []
        node.create_subscription(ObjectPoses, "/causeway/objects", got.append, 10)
        near = {"button", "bowl", "plate", "corn"}
        assert spin_until(executor, lambda: got and near <= set(got[-1].names), 90), \
            (tmp_path / "tag_localizer.log").read_text() + (tmp_path / "sim_node.log").read_text()
        _move_arm(_arm_publisher(node, executor), overview, 2.0)
        assert spin_until(executor, lambda: "shelf" in got[-1].names, 30), (tmp_path / "tag_localizer.log").read_text()
        spin_until(executor, lambda: False, 1.0)
        errors = {}
        for msg in got:
            for name, pose in zip(msg.names, msg.poses):
                p = np.array([pose.position.x, pose.position.y, pose.position.z])
                errors[name] = max(errors.get(name, 0.0), 1000 * float(np.linalg.norm(p - truth[name][0])))
        assert all(e <= 15.0 for e in errors.values()), errors
        assert all(proc.poll() is None for proc in procs.values())


@pytest.mark.sim
def test_calibrate_hand_eye_from_a_live_stream_while_the_arm_is_moved(ros_env, ros_client, tmp_path):
    """``causeway calibrate hand-eye`` as on the robot: the operator moves the arm through views
    (here: trajectories to four of the twin's views, each held still); the verb takes a view at
    each and writes the wrist camera's pose in link6 within 3 mm / 0.3 deg of the twin's mount."""
    import math
    import sys

    import mujoco

    from causeway_core.camera_calibration import load_camera_calibration
    from causeway_core.tags import transform
    from causeway_ros.calibrate_cli import SIM_HAND_EYE_VIEWS
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    world.reset("button", 0, 0)
    body = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, "link6")
    T_base_link6 = transform(world.data.xpos[body], world.data.xmat[body].reshape(3, 3))
    truth = np.linalg.inv(T_base_link6) @ world.camera_pose("wrist")
    world.close()
    home, views = _view_joints(SIM_HAND_EYE_VIEWS[:4])
    out_file = tmp_path / "camera_calibration.yaml"
    node, executor = ros_client
    causeway = str(Path(sys.executable).parent / "causeway")
    with running({"sim_node": sim_node(*WRIST_STREAM)}, ros_env, tmp_path):
        with open(tmp_path / "calibrate.log", "w") as log:
            verb = subprocess.Popen([causeway, "calibrate", "hand-eye", "--image-topic", "/camera/wrist_hd/image_raw",
                                     "--views", "4", "--still", "0.4", "--timeout", "150", "--file", str(out_file)],
                                    env=ros_env, stdout=log, stderr=subprocess.STDOUT)
            try:
                arm = _arm_publisher(node, executor)
                views_taken = lambda: (tmp_path / "calibrate.log").read_text().count("view ")  # noqa: E731
                spin_until(executor, lambda: False, 8.0)  # the verb starts and subscribes (the arm is still at home)
                for q in views:
                    before = views_taken()
                    _move_arm(arm, q, 1.5)
                    # the verb takes the view once the arm has stood still (sim time: slower under load)
                    spin_until(executor, lambda: views_taken() > before or verb.poll() is not None, 30.0)
                verb.wait(60)
            finally:
                if verb.poll() is None:
                    verb.kill()
    text = (tmp_path / "calibrate.log").read_text()
    assert verb.returncode == 0, text
    assert text.count("view ") >= 4, text
    wrist = load_camera_calibration(out_file)["wrist"]
    assert wrist.parent == "link6" and (wrist.width, wrist.height) == (800, 800)
    d = np.linalg.inv(truth) @ wrist.pose
    assert np.linalg.norm(d[:3, 3]) < 0.003, d[:3, 3]
    assert math.degrees(math.acos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))) < 0.3


def test_a_camera_missing_from_the_calibration_stops_the_node(ros_env, tmp_path):
    out = subprocess.run([str(TAG_LOCALIZER), "--ros-args", "-p", "camera:=side"], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out
    assert "tag_localizer: refusing to start" in out.stderr and "'side' is not in the calibration file" in out.stderr
