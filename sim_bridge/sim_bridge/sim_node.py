"""``ros2 run sim_bridge sim_node``: the MuJoCo twin speaking exactly the xArm stack's topics.

A thin shell over :class:`sim_bridge.world.SimWorld` (DESIGN.md §4). Publishes what
joint_state_broadcaster, the cameras and perception publish on the robot — ``/joint_states``
(joint1…joint6 + drive_joint; reliable, volatile, keep last 10, as joint_state_broadcaster), ``/camera/{front,wrist}/image_raw`` (rgb8) + ``camera_info``,
``/camera/<tag_stream_camera>_hd/image_raw`` (mono8, with the AprilTag cards; only with ``tag_stream_rate_hz`` > 0),
``/causeway/objects`` (ground-truth poses; not with ``ground_truth_objects:=false``, where another
node publishes them as on the robot: scene_publisher), ``/clock`` (sim time) — and consumes the two
JointTrajectory topics with JointTrajectoryController semantics (sim_bridge.trajectory: a
message the real controller discards — empty, partial, unknown joints — is logged and changes
nothing; holding is a one-point trajectory at the measured joints).

Extra, sim only: ``/sim/task_status`` (std_msgs/String, JSON: sim time, policy step, success of
every task, the held object, the trajectories each controller rejected; transient-local) and the
``~/reset`` service (causeway_msgs/ResetSim).

Time: the published clock starts at 0 and only moves forward (a reset does not rewind it); physics
advances in ticks of ``1 / joint_state_rate_hz``; with ``real_time_factor`` 1 it
is paced to the wall clock (0 = as fast as possible). When it cannot keep up it says so (once
every 10 s) and keeps going slower than real time — every node runs on /clock, so the closed loop
stays consistent.
"""

from __future__ import annotations

import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.exceptions import ParameterException  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Pose  # noqa: E402
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image, JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from causeway_core.camera_calibration import pinhole_K  # noqa: E402
from causeway_msgs.msg import ObjectPoses  # noqa: E402
from causeway_msgs.srv import ResetSim  # noqa: E402
from sim_bridge.config import ARM_JOINTS, GRIPPER_CLOSED_RAD, GRIPPER_JOINT  # noqa: E402
from sim_bridge.scene import OBJECT_NAMES  # noqa: E402
from sim_bridge.trajectory import TrajectoryFollower, TrajectoryRejected  # noqa: E402
from sim_bridge.world import SimWorld  # noqa: E402

TASKS = ("button", "plate", "shelf", "corn")
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
STATUS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# As ros2_control's joint_state_broadcaster (system default QoS): a default subscriber receives it,
# and a best-effort one (the policy node's) does too.
JOINT_STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
# The localizer's stream: one frame is megabytes; keep only the newest, delivered whole.
TAG_STREAM_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ("task", "button", "scene layout / initial-state family (button, plate, shelf, corn)"),
    ("init_index", 0, "initial-state index 0..7"),
    ("seed", 0, "seed of the initial-state noise"),
    ("render", True, "render and publish the cameras"),
    ("camera_rate_hz", 10.0, "camera publication rate"),
    ("joint_state_rate_hz", 50.0, "physics tick and /joint_states rate (divides 1/timestep)"),
    ("objects_rate_hz", 10.0, "/causeway/objects rate"),
    ("ground_truth_objects", True, "publish the sim's ground-truth /causeway/objects (false: another node "
                                   "publishes them, e.g. scene_publisher, as on the robot)"),
    ("tag_stream_rate_hz", 0.0, "rate of /camera/<tag_stream_camera>_hd/image_raw (0 = off): that camera at "
                                "tag_stream_size px with the AprilTag cards drawn, for tag_localizer"),
    ("tag_stream_camera", "front", "the camera of the tag stream: front or wrist"),
    ("tag_stream_size", 1600, "width = height [px] of the tag stream (mono8)"),
    ("status_rate_hz", 2.0, "/sim/task_status rate"),
    ("real_time_factor", 1.0, "sim seconds per wall second (0 = as fast as possible)"),
)
# Accepted ranges (inclusive), checked by rclpy when the parameter is declared: a value outside
# stops the node at start with the parameter's name and range. Every parameter is read once, at
# start, so all are read-only (a later change would not apply).
BOUNDS: dict[str, tuple[float, float]] = {
    "init_index": (0, 7),
    "seed": (0, 2**31 - 1),
    "camera_rate_hz": (0.1, 60.0),
    "joint_state_rate_hz": (1.0, 1000.0),
    "objects_rate_hz": (0.1, 100.0),
    "status_rate_hz": (0.1, 50.0),
    "tag_stream_rate_hz": (0.0, 30.0),
    "tag_stream_size": (224, 2048),
    "real_time_factor": (0.0, 100.0),
}


def descriptor(name: str, default, text: str) -> ParameterDescriptor:
    d = ParameterDescriptor(description=text, read_only=True)
    if name in BOUNDS:
        lo, hi = BOUNDS[name]
        if isinstance(default, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        else:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        d.additional_constraints = f"{lo} <= {name} <= {hi}"
    return d


def _stamp(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def camera_info(width: int, height: int, fovy_deg: float) -> CameraInfo:
    """Pinhole intrinsics of a MuJoCo camera (camera_calibration.pinhole_K), no distortion."""
    K = pinhole_K(width, height, fovy_deg)
    info = CameraInfo()
    info.width, info.height = width, height
    info.distortion_model = "plumb_bob"
    info.d = [0.0] * 5
    info.k = [float(v) for v in K.reshape(9)]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [*info.k[:3], 0.0, *info.k[3:6], 0.0, *info.k[6:], 0.0]
    return info


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_node")
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, descriptor(name, default, text))
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        if p("task") not in TASKS:
            raise ValueError(f"parameter task must be one of {list(TASKS)}, got {p('task')!r}")
        self.render = bool(p("render"))
        self.world = SimWorld(render=self.render)
        tick = 1.0 / float(p("joint_state_rate_hz"))
        self.substeps = max(1, round(tick / self.world.sim.timestep))
        self.tick = self.substeps * self.world.sim.timestep
        self.rtf = float(p("real_time_factor"))
        self.periods = {
            "camera": 1.0 / float(p("camera_rate_hz")),
            "objects": 1.0 / float(p("objects_rate_hz")),
            "status": 1.0 / float(p("status_rate_hz")),
        }
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.joint_pub = self.create_publisher(JointState, "/joint_states", JOINT_STATE_QOS)
        self.image_pubs = {c: self.create_publisher(Image, f"/camera/{c}/image_raw", qos_profile_sensor_data)
                           for c in ("front", "wrist")}
        self.info_pubs = {c: self.create_publisher(CameraInfo, f"/camera/{c}/camera_info", qos_profile_sensor_data)
                          for c in ("front", "wrist")}
        self.infos = {c: camera_info(cfg.width, cfg.height, cfg.fovy_deg) for c, cfg in self.world.cameras.items()}
        self.tag_stream_size = int(p("tag_stream_size"))
        if float(p("tag_stream_rate_hz")) > 0:
            self.periods["tag_stream"] = 1.0 / float(p("tag_stream_rate_hz"))
            self.tag_camera = str(p("tag_stream_camera"))
            if self.tag_camera not in self.world.cameras:
                raise ValueError(f"parameter tag_stream_camera must be one of {sorted(self.world.cameras)}, "
                                 f"got {self.tag_camera!r}")
            hd = f"/camera/{self.tag_camera}_hd"
            self.tag_image_pub = self.create_publisher(Image, f"{hd}/image_raw", TAG_STREAM_QOS)
            self.tag_info_pub = self.create_publisher(CameraInfo, f"{hd}/camera_info", TAG_STREAM_QOS)
            self.tag_info = camera_info(self.tag_stream_size, self.tag_stream_size,
                                        self.world.cameras[self.tag_camera].fovy_deg)
        self.ground_truth_objects = bool(p("ground_truth_objects"))
        self.objects_pub = (self.create_publisher(ObjectPoses, "/causeway/objects", 10)
                            if self.ground_truth_objects else None)
        self.status_pub = self.create_publisher(String, "/sim/task_status", STATUS_QOS)
        self.create_subscription(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", self._on_arm, COMMAND_QOS)
        self.create_subscription(
            JointTrajectory, "/xarm_gripper_traj_controller/joint_trajectory", self._on_gripper, COMMAND_QOS
        )
        self.create_service(ResetSim, "~/reset", self._on_reset)
        self.t = 0.0  # the published sim clock [s]: monotonic across resets
        self.rejected = {"arm": 0, "gripper": 0}  # trajectories the controllers discarded (in /sim/task_status)
        self._reset(str(p("task")), int(p("init_index")), int(p("seed")))
        self._warned_at = -1e9
        self.get_logger().info(
            f"sim_node: {self.tick * 1000:.0f} ms ticks, rtf {self.rtf or 'max'}, render {self.render}"
        )

    # ------------------------------------------------------------------ commands

    def _reset(self, task: str, init_index: int, seed: int) -> None:
        self.world.reset(task, init_index, seed)
        self.arm = TrajectoryFollower(ARM_JOINTS, self.world.arm_q())
        self.gripper = TrajectoryFollower((GRIPPER_JOINT,), np.array([self.world.gripper_closure() * GRIPPER_CLOSED_RAD]))
        self.t_start = self.t
        self.next = {k: self.t for k in self.periods}
        self.reset_info = {"task": task, "init_index": init_index, "seed": seed}

    def _on_reset(self, request, response):
        try:
            self._reset(request.task, int(request.init_index), int(request.seed))
            response.success, response.message = True, f"reset to {request.task} #{request.init_index} seed {request.seed}"
        except (ValueError, KeyError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def _on_arm(self, msg: JointTrajectory) -> None:
        self._command(self.arm, msg, "arm")

    def _on_gripper(self, msg: JointTrajectory) -> None:
        self._command(self.gripper, msg, "gripper")

    def _command(self, follower: TrajectoryFollower, msg: JointTrajectory, which: str) -> None:
        """JTC's rules (sim_bridge.trajectory): a rejected message is logged and changes nothing."""
        times = [pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec for pt in msg.points]
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec  # on /clock: sim time
        try:
            follower.command(self.t, msg.joint_names, times, [list(pt.positions) for pt in msg.points],
                             start_time=stamp if stamp != 0.0 else None,
                             velocities=[list(pt.velocities) for pt in msg.points])
        except TrajectoryRejected as exc:
            self.rejected[which] += 1
            self.get_logger().warning(f"{which} trajectory rejected: {exc}", throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ physics + publishing

    def step_once(self) -> None:
        t_next = self.t + self.tick
        q = self.arm.setpoint(t_next)
        g = float(self.gripper.setpoint(t_next)[0]) / GRIPPER_CLOSED_RAD
        self.world.advance_setpoints(q, g, self.substeps)
        self.t = t_next
        self.world.step_count = int(round((self.t - self.t_start) / self.world.dt))
        stamp = _stamp(self.t)
        self.clock_pub.publish(Clock(clock=stamp))
        self._publish_joints(stamp)
        if self.t + 1e-9 >= self.next["objects"]:
            self.next["objects"] += self.periods["objects"]
            if self.objects_pub is not None:
                self._publish_objects(stamp)
        if self.render and self.t + 1e-9 >= self.next["camera"]:
            self.next["camera"] += self.periods["camera"]
            self._publish_images(stamp)
        if "tag_stream" in self.periods and self.t + 1e-9 >= self.next["tag_stream"]:
            self.next["tag_stream"] += self.periods["tag_stream"]
            self._publish_tag_stream(stamp)
        if self.t + 1e-9 >= self.next["status"]:
            self.next["status"] += self.periods["status"]
            self._publish_status()

    def _publish_joints(self, stamp: Time) -> None:
        msg = JointState()
        msg.header.stamp = stamp
        msg.name = [*ARM_JOINTS, GRIPPER_JOINT]
        d = self.world.data
        msg.position = [float(x) for x in self.world.arm_q()] + [self.world.gripper_closure() * GRIPPER_CLOSED_RAD]
        msg.velocity = [float(x) for x in d.qvel[self.world._arm_dadr]] + [0.0]
        self.joint_pub.publish(msg)

    def _publish_objects(self, stamp: Time) -> None:
        msg = ObjectPoses()
        msg.stamp = stamp
        for name, (pos, quat) in self.world.object_poses().items():
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = (float(v) for v in pos)
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in quat)
            msg.names.append(name)
            msg.poses.append(pose)
        self.objects_pub.publish(msg)

    def _publish_images(self, stamp: Time) -> None:
        for cam, pub in self.image_pubs.items():
            img = self.world.render(cam)
            msg = Image()
            msg.header.stamp = stamp
            msg.header.frame_id = f"{cam}_camera"
            msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
            msg.encoding, msg.is_bigendian, msg.step = "rgb8", 0, int(img.shape[1]) * 3
            msg.data = img.tobytes()
            pub.publish(msg)
            info = self.infos[cam]
            info.header.stamp = stamp
            info.header.frame_id = msg.header.frame_id
            self.info_pubs[cam].publish(info)

    def _publish_tag_stream(self, stamp: Time) -> None:
        """The tag stream's camera at tag_stream_size px with the tag cards drawn (scene.TAG_GROUP),
        mono8: what tag_localizer reads (a real camera's full-resolution stream)."""
        n = self.tag_stream_size
        rgb = self.world.render(self.tag_camera, size=(n, n), tags=True)
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        msg = Image()
        msg.header.stamp = stamp
        msg.header.frame_id = f"{self.tag_camera}_camera"
        msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step = n, n, "mono8", 0, n
        msg.data = gray.tobytes()
        self.tag_image_pub.publish(msg)
        self.tag_info.header.stamp = stamp
        self.tag_info.header.frame_id = msg.header.frame_id
        self.tag_info_pub.publish(self.tag_info)

    def _publish_status(self) -> None:
        status = {
            "t": round(self.t - self.t_start, 4),
            "step": self.world.step_count,
            "success": {task: bool(self.world.success(task)) for task in TASKS},
            "held": self.world.held_object(),
            "rejected_trajectories": dict(self.rejected),
            **self.reset_info,
        }
        self.status_pub.publish(String(data=json.dumps(status)))

    def pace(self, wall_start: float, sim_start: float) -> None:
        """Sleep so sim time does not run ahead of rtf × wall time; report when it falls behind."""
        if self.rtf <= 0:
            return
        ahead = (self.t - sim_start) / self.rtf - (time.monotonic() - wall_start)
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.5 and time.monotonic() - self._warned_at > 10.0:
            self._warned_at = time.monotonic()
            rate = (self.t - sim_start) / max(time.monotonic() - wall_start, 1e-9)
            self.get_logger().warning(f"cannot keep up: running at {rate:.2f}x real time (asked {self.rtf}x)")


def main(argv: list[str] | None = None) -> int:
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        try:
            node = SimNode()
        except (ParameterException, ValueError) as exc:  # a parameter out of range: say which
            print(f"sim_node: refusing to start: {exc}", file=sys.stderr)
            return 2
        wall0, sim0 = time.monotonic(), node.t
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.0)
            node.step_once()
            node.pace(wall0, sim0)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.world.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
