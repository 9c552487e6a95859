"""``ros2 run causeway_ros tag_localizer``: object poses from AprilTags on ``/causeway/objects``.

The second source of object poses on the robot (the first: ``scene_publisher``, a calibrated
file). A thin shell over :class:`causeway_core.localizer.TagLocalizer`: each frame of
``image_topic`` (mono8 / rgb8 / bgr8) is searched for the tags of ``tags.yaml``
(``causeway_core.tags``), each object tag gives its object's pose in ``link_base`` through the
camera's calibrated pose (``camera_calibration.yaml``, ``causeway calibrate extrinsics``; for the
wrist camera, parent ``link6`` from ``causeway calibrate hand-eye``, the pose at each frame is
FK_link6 of the ``/joint_states`` at the frame's stamp, interpolated; a frame the joint states do
not bracket within ``max_joint_skew_ms`` is refused, ``no_joint_state``), and the
tracked poses are published every ``1 / rate_hz`` s, each with the stamp of the frame that last
measured it (``ObjectPoses.measured``). An object not seen keeps its last pose while that stamp
ages; the policy node holds when the write steers by a pose older than its ``stale_objects_ms``.
Objects never seen are absent (the policy node holds with ``missing_objects`` when it needs them).

Intrinsics: the camera's ``camera_info`` (``camera_info_source: topic``), or the calibration file's
for cameras that publish none (``file``: the node then serves them on the camera_info topic, stamped
as each frame, for the recorder and other readers). Bad input is refused with a reason, never turned into a
pose: no ``camera_info`` yet, an image whose size differs from its intrinsics, an unknown encoding,
and per tag the causes of ``causeway_core.localizer`` (duplicate tag, outside the workspace, a jump
> ``max_jump_m``), all counted and logged (throttled).

QoS: images and camera_info best effort, newest only (matches a camera driver's sensor-data
publisher and a reliable one); /joint_states (wrist camera only) sensor data, as the policy node
reads it; /causeway/objects reliable, depth 10, as sim_node publishes it.
"""

from __future__ import annotations

import sys
from collections import Counter

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState

from causeway_msgs.msg import ObjectPoses
from causeway_ros.node_main import spin_node
from causeway_ros.parameters import read_only_descriptor

OBJECTS_TOPIC = "/causeway/objects"
OBJECTS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
FRAME_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=qos_profile_sensor_data.durability)
SOURCES = ("topic", "file")

PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ("image_topic", "", "the camera stream to search for tags ('' = /camera/<camera>/image_raw; the sim's: "
                        "/camera/<camera>_hd/image_raw)"),
    ("camera_info_topic", "", "its intrinsics ('' = the image topic's sibling camera_info)"),
    ("camera", "front", "the camera's name in camera_calibration.yaml (its pose in link_base, or in link6 "
                        "for a camera on the flange)"),
    ("camera_info_source", "topic", "topic: intrinsics from camera_info; file: from camera_calibration.yaml, "
                                    "served on the camera_info topic"),
    ("tags_file", "", "tag layout ('' = hardware_config/config/tags.yaml)"),
    ("calibration_file", "", "camera calibration ('' = hardware_config/config/camera_calibration.yaml)"),
    ("rate_hz", 10.0, "publication rate of /causeway/objects"),
    ("smoothing", 0.5, "weight of a new measurement in the exponential filter (1 = none)"),
    ("max_jump_m", 0.05, "a measurement farther than this from the tracked pose is refused ..."),
    ("jump_confirm_frames", 3, "... unless this many consecutive frames agree on the new place"),
    ("stale_after_s", 2.0, "an object not measured for longer is logged as stale (the policy node's own "
                           "threshold, stale_objects_ms, decides its holds)"),
    ("max_joint_skew_ms", 30.0, "camera on the flange: the farthest a frame's stamp may be from a /joint_states "
                                "sample (else the frame is refused: where the camera was is not known)"),
)
BOUNDS = {"rate_hz": (0.1, 100.0), "smoothing": (0.01, 1.0), "max_jump_m": (0.001, 1.0),
          "jump_confirm_frames": (1, 100), "stale_after_s": (0.05, 60.0), "max_joint_skew_ms": (1.0, 500.0)}


def image_gray(msg: Image) -> np.ndarray:
    """(H, W) uint8 of a mono8 / rgb8 / bgr8 image; ValueError for anything else or a short buffer."""
    channels = {"mono8": 1, "rgb8": 3, "bgr8": 3}.get(msg.encoding)
    if channels is None:
        raise ValueError(f"encoding {msg.encoding!r} (mono8, rgb8, bgr8)")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w * channels or data.size < step * h:
        raise ValueError(f"{w}x{h} {msg.encoding} with step {step} in {data.size} bytes")
    img = data[: step * h].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if channels == 1:
        return img[:, :, 0]
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY if msg.encoding == "rgb8" else cv2.COLOR_BGR2GRAY)


def camera_info_message(width: int, height: int, K: np.ndarray, D: np.ndarray) -> CameraInfo:
    """CameraInfo of a calibration file's intrinsics (plumb_bob, no rectification)."""
    info = CameraInfo()
    info.width, info.height = int(width), int(height)
    info.distortion_model = "plumb_bob"
    info.d = [float(v) for v in np.asarray(D, dtype=float).reshape(-1)]
    info.k = [float(v) for v in np.asarray(K, dtype=float).reshape(9)]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [*info.k[:3], 0.0, *info.k[3:6], 0.0, *info.k[6:], 0.0]
    return info


def _stamp(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class TagLocalizerNode(Node):
    def __init__(self) -> None:
        super().__init__("tag_localizer")
        for name, default, text in PARAMETERS:
            self.declare_parameter(name, default, read_only_descriptor(name, default, text, BOUNDS))
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        if p("camera_info_source") not in SOURCES:
            raise ValueError(f"parameter camera_info_source must be one of {list(SOURCES)}, got {p('camera_info_source')!r}")
        from causeway_core.camera_calibration import load_camera_calibration
        from causeway_core.localizer import LocalizerConfig, TagLocalizer
        from causeway_core.tags import load_tag_layout

        self.layout = load_tag_layout(p("tags_file") or None)
        cameras = load_camera_calibration(p("calibration_file") or None)
        if p("camera") not in cameras:
            raise ValueError(f"camera {p('camera')!r} is not in the calibration file (has {sorted(cameras)}): "
                             "run `causeway calibrate extrinsics`")
        self.calibration = cameras[p("camera")]
        self.localizer = TagLocalizer(self.layout, LocalizerConfig(
            smoothing=float(p("smoothing")), max_jump_m=float(p("max_jump_m")),
            jump_confirm_frames=int(p("jump_confirm_frames")), stale_after_s=float(p("stale_after_s"))))
        self.intrinsics: tuple[int, int, np.ndarray, np.ndarray] | None = None  # width, height, K, D
        if p("camera_info_source") == "file":
            c = self.calibration
            self.intrinsics = (c.width, c.height, c.K, c.D)
        image_topic = str(p("image_topic")) or f"/camera/{self.calibration.name}/image_raw"
        info_topic = str(p("camera_info_topic")) or image_topic.rsplit("/", 1)[0] + "/camera_info"
        self.refused: Counter = Counter()  # frames refused, by cause
        self.frames = 0
        self.create_subscription(Image, image_topic, self._on_image, FRAME_QOS)
        self.joints = None  # a camera on the flange: where it was at each frame
        if self.calibration.on_arm:
            from causeway_core.kinematics import XArm6Kinematics
            from causeway_core.localizer import JointHistory

            self.kin = XArm6Kinematics()
            self.joints = JointHistory(max_skew_s=float(p("max_joint_skew_ms")) / 1000.0)
            self.create_subscription(JointState, "/joint_states", self._on_joint_state, qos_profile_sensor_data)
        self.info_pub = None
        if self.intrinsics is None:
            self.create_subscription(CameraInfo, info_topic, self._on_info, FRAME_QOS)
        else:  # serve the file's intrinsics for a camera that publishes none
            self.info_pub = self.create_publisher(CameraInfo, info_topic, qos_profile_sensor_data)
            self.info_msg = camera_info_message(*self.intrinsics)
        self.pub = self.create_publisher(ObjectPoses, OBJECTS_TOPIC, OBJECTS_QOS)
        self.create_timer(1.0 / float(p("rate_hz")), self.publish_now)
        self._stale_logged: set[str] = set()
        self.get_logger().info(
            f"tag_localizer: tags {sorted(self.layout.objects)} on {image_topic}, intrinsics from "
            f"{info_topic if self.intrinsics is None else 'the calibration file'}, camera {self.calibration.name!r}")

    def _on_info(self, msg: CameraInfo) -> None:
        K = np.asarray(msg.k, dtype=float).reshape(3, 3)
        if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.all(np.isfinite(K)):
            self._refuse("bad_camera_info", f"camera_info K {list(msg.k)} is not a camera matrix")
            return
        D = np.asarray(msg.d, dtype=float) if msg.distortion_model in ("plumb_bob", "rational_polynomial") else None
        if msg.d and D is None:
            self._refuse("bad_camera_info", f"distortion model {msg.distortion_model!r} (plumb_bob, rational_polynomial)")
            return
        self.intrinsics = (int(msg.width), int(msg.height), K, D)

    def _on_joint_state(self, msg: JointState) -> None:
        from causeway_ros.ros_conversions import joint_state_arrays, stamp_seconds

        try:
            q, _closure = joint_state_arrays(msg)
        except ValueError as exc:
            self._refuse("bad_joint_state", f"/joint_states refused: {exc}")
            return
        self.joints.add(stamp_seconds(msg.header.stamp), q)

    def _camera_pose(self, stamp: float) -> np.ndarray | None:
        """The camera's pose in link_base at ``stamp`` (None, refused: the joints then are unknown)."""
        if self.joints is None:
            return self.calibration.pose
        q = self.joints.at(stamp)
        if q is None:
            self._refuse("no_joint_state", f"no /joint_states within {1000 * self.joints.max_skew_s:.0f} ms of the "
                         f"frame: where the {self.calibration.name} camera was is not known")
            return None
        from causeway_core.tags import transform

        return self.calibration.base_pose(transform(*self.kin.frame_pose(q, self.calibration.parent)))

    def _refuse(self, cause: str, detail: str) -> None:
        self.refused[cause] += 1
        self.get_logger().warning(f"[{cause}] {detail}", throttle_duration_sec=5.0)

    def _on_image(self, msg: Image) -> None:
        if self.intrinsics is None:
            self._refuse("no_camera_info", "no camera_info yet: not localizing (camera_info_source:=file "
                         "uses camera_calibration.yaml's intrinsics)")
            return
        width, height, K, D = self.intrinsics
        if (int(msg.width), int(msg.height)) != (width, height):
            self._refuse("size_mismatch", f"image {msg.width}x{msg.height} but intrinsics for {width}x{height}")
            return
        try:
            gray = image_gray(msg)
        except ValueError as exc:
            self._refuse("bad_image", f"image refused: {exc}")
            return
        from causeway_core.tags import detect_tags

        if self.info_pub is not None:
            self.info_msg.header = msg.header
            self.info_pub.publish(self.info_msg)
        stamp = float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)
        T_base_camera = self._camera_pose(stamp)
        if T_base_camera is None:
            return
        outcome = self.localizer.update(detect_tags(gray, self.layout.family), T_base_camera, K, D, stamp)
        self.frames += 1
        for name, cause in outcome.items():
            if cause != "accepted":
                self._refuse(cause, f"{name}: measurement refused ({cause})")

    def publish_now(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        tracks = self.localizer.poses(now)
        stale = {n for n, t in tracks.items() if t.stale}
        if stale - self._stale_logged:
            self.get_logger().warning(f"not seen for over {self.localizer.config.stale_after_s:.1f} s (stale): "
                                      f"{', '.join(sorted(stale))}", throttle_duration_sec=5.0)
        self._stale_logged = stale
        if not tracks:
            return
        msg = ObjectPoses()
        msg.stamp = _stamp(now)
        for name, t in tracks.items():
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = (float(v) for v in t.position)
            q = t.orientation
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (float(v) for v in q)
            msg.names.append(name)
            msg.poses.append(pose)
            msg.measured.append(_stamp(t.last_seen))
        self.pub.publish(msg)


def main(argv: list[str] | None = None) -> int:
    return spin_node(TagLocalizerNode, "tag_localizer", argv)


if __name__ == "__main__":
    sys.exit(main())
