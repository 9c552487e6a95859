"""The ``causeway calibrate`` verb: cameras of the cell (``causeway_core.camera_calibration``).

``causeway calibrate extrinsics [--camera front] [--file F]`` solves the camera's pose in
``link_base`` from the reference tags of ``tags.yaml`` (fixed to the table at taught poses) and
writes it, with the intrinsics of the stream it used and the reprojection error, as the camera's
entry of F (default ``hardware_config/config/camera_calibration.yaml``; the other cameras are
kept). Frames come from

* a live camera: ``--image-topic`` (default ``/camera/front/image_raw``) and its ``camera_info``
  (``--camera-info-topic``; ``--intrinsics-from-file`` takes F's for a camera that publishes
  none); ``--frames`` frames of the still camera are pooled;
* the MuJoCo twin: ``--sim`` renders its front camera at ``--size`` px with the tags drawn, no ROS.

``causeway calibrate hand-eye [--camera wrist] [--views 6] [--file F]`` solves the pose of a camera
on the flange in ``link6`` (the eye-in-hand calibration): the operator moves the arm (freedrive,
the pendant) to ``--views`` poses from which the camera sees reference tags and holds each still;
a view is taken when the joints have stood still for ``--still`` s and differ from every view
taken so far by more than 0.1 rad, with the joints measured at the frame's stamp. Each view puts
the table's reference corners in link6 through FK, and one PnP over all views gives
T_link6_camera (``causeway_core.camera_calibration.solve_camera_pose``). ``--sim`` drives the
twin's arm to six views of its own (IK) and renders its wrist camera with the tags drawn.

Refused (exit 1, nothing written) with fewer than ``--min-tags`` distinct reference tags seen or a
reprojection error above ``--max-rms`` px (hand-eye: also fewer than ``--min-views`` views that saw
a reference tag, or one view above twice that: the arm moved while it was taken): a reference tag
moved, its size or pose is wrong in tags.yaml, or the intrinsics do not belong to the stream.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def _default_file() -> Path:
    from causeway_core.paths import hardware_config_dir

    return hardware_config_dir() / "config" / "camera_calibration.yaml"


def sim_frames(size: int, camera: str = "front"):
    """One rendered frame of the twin's camera with the tags drawn: ([rgb], K, D (None), (w, h))."""
    from causeway_core.camera_calibration import pinhole_K
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    try:
        world.reset("button", 0, 0)
        rgb = world.render(camera, size=(size, size), tags=True)
        return [rgb], pinhole_K(size, size, world.cameras[camera].fovy_deg), None, (size, size)
    finally:
        world.close()


# The twin's hand-eye views: TCP position in link_base [m] and a turn [rad] about link_base z of
# the home orientation (gripper down); each sees two reference tags from its own angle.
SIM_HAND_EYE_VIEWS = (((0.25, 0.40, 0.45), -0.4), ((0.25, 0.40, 0.35), 0.4), ((0.45, 0.40, 0.35), 0.0),
                      ((0.35, 0.40, 0.35), -0.4), ((0.25, -0.40, 0.45), 0.4), ((0.25, -0.40, 0.35), -0.4))


# A live view: the joints stood still (every joint within STILL_TOL_RAD) for --still s, and differ
# from every view taken before by more than VIEW_SEPARATION_RAD (norm over the six joints).
STILL_TOL_RAD = 2e-4
VIEW_SEPARATION_RAD = 0.1


def view_joints(kin, q_home, views=SIM_HAND_EYE_VIEWS) -> list[np.ndarray]:
    """Joints (IK from ``q_home``) that put the TCP at each (position, turn about z of the home
    orientation) view; ValueError for a view the arm cannot reach."""
    from scipy.spatial.transform import Rotation

    R_home = kin.fk(q_home)[1]
    out = []
    for position, turn in views:
        ik = kin.ik(np.asarray(position), Rotation.from_rotvec([0.0, 0.0, turn]).as_matrix() @ R_home, q_home)
        if not ik.converged:
            raise ValueError(f"the twin cannot reach the hand-eye view {position}, turn {turn} rad")
        out.append(ik.q)
    return out


def sim_views(size: int, camera: str = "wrist"):
    """The twin's arm at each of SIM_HAND_EYE_VIEWS (IK from home, then set there): its camera's
    frame with the tags drawn and the joints measured there. ([rgb], [q], K, D (None), (w, h))."""
    from causeway_core.camera_calibration import pinhole_K
    from causeway_core.kinematics import XArm6Kinematics
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    try:
        world.reset("button", 0, 0)
        images, joints = [], []
        for q in view_joints(XArm6Kinematics(), world.arm_q()):
            world.set_joint_state(q)
            images.append(world.render(camera, size=(size, size), tags=True))
            joints.append(world.arm_q())
        return images, joints, pinhole_K(size, size, world.cameras[camera].fovy_deg), None, (size, size)
    finally:
        world.close()


def live_views(image_topic: str, info_topic: str | None, views: int, timeout: float, still_s: float):
    """``views`` frames of ``image_topic``, each taken with the arm still and away from the views
    before, and the joints at its stamp; with ``info_topic``'s intrinsics (None: not read).
    ([gray], [q], K | None, D | None, (w, h) | None)."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image, JointState

    from causeway_core.localizer import JointHistory
    from causeway_ros.ros_conversions import joint_state_arrays, stamp_seconds
    from causeway_ros.security import operator_init_args
    from causeway_ros.tag_localizer import image_gray

    history = JointHistory(horizon_s=max(3.0, 2 * still_s))
    latest, info, images, joints = [], [], [], []

    def on_joints(msg: JointState) -> None:
        try:
            history.add(stamp_seconds(msg.header.stamp), joint_state_arrays(msg)[0])
        except ValueError:
            pass  # a malformed joint state is no place the arm was

    def on_image(msg: Image) -> None:
        latest[:] = [msg]  # only the newest frame is a candidate view

    rclpy.init(args=operator_init_args())
    node = rclpy.create_node("causeway_calibrate")
    try:
        node.create_subscription(Image, image_topic, on_image, qos_profile_sensor_data)
        node.create_subscription(JointState, "/joint_states", on_joints, qos_profile_sensor_data)
        if info_topic is not None:
            node.create_subscription(CameraInfo, info_topic, info.append, qos_profile_sensor_data)
        deadline = time.monotonic() + timeout
        while len(images) < views and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if not latest or not history.still(still_s, STILL_TOL_RAD):
                continue
            msg = latest.pop()
            stamp = stamp_seconds(msg.header.stamp)
            q = history.at(stamp)
            if q is None or stamp < history.newest - still_s:
                continue  # no joints at the frame, or a frame from before the arm came to rest
            if any(np.linalg.norm(q - other) < VIEW_SEPARATION_RAD for other in joints):
                continue
            images.append(image_gray(msg))
            joints.append(q)
            print(f"view {len(images)}/{views} at joints {np.round(q, 3).tolist()} rad", flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    size = (int(images[0].shape[1]), int(images[0].shape[0])) if images else None
    return (images, joints, *_intrinsics(info, size), size)


def _intrinsics(info: list, size: tuple[int, int] | None):
    """(K, D) of the newest camera_info in ``info`` ((None, None) when none came); ValueError when
    it is for another image size than the frames'."""
    if not info:
        return None, None
    if size is not None and (int(info[-1].width), int(info[-1].height)) != size:
        raise ValueError(f"camera_info is for {info[-1].width}x{info[-1].height}, the images are {size}")
    return (np.asarray(info[-1].k, dtype=float).reshape(3, 3),
            np.asarray(info[-1].d, dtype=float) if len(info[-1].d) else None)


def live_frames(image_topic: str, info_topic: str | None, frames: int, timeout: float):
    """``frames`` images of ``image_topic`` and (unless ``info_topic`` is None) its camera_info."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    from causeway_ros.security import operator_init_args
    from causeway_ros.tag_localizer import image_gray

    images, info = [], []
    rclpy.init(args=operator_init_args())
    node = rclpy.create_node("causeway_calibrate")
    try:
        node.create_subscription(Image, image_topic, images.append, qos_profile_sensor_data)
        if info_topic is not None:
            node.create_subscription(CameraInfo, info_topic, info.append, qos_profile_sensor_data)
        deadline = time.monotonic() + timeout
        while (len(images) < frames or (info_topic is not None and not info)) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    grays = [image_gray(m) for m in images[:frames]]
    size = (int(images[0].width), int(images[0].height)) if images else None
    return (grays, *_intrinsics(info, size), size)


def calibrate(verb: str, argv: list[str]) -> int:
    """``causeway calibrate extrinsics`` (a fixed camera, parent link_base) or ``hand-eye`` (a camera
    on the flange, parent link6): module docstring."""
    hand_eye = verb == "hand-eye"
    camera = "wrist" if hand_eye else "front"
    parser = argparse.ArgumentParser(
        prog=f"causeway calibrate {verb}",
        description=("a flange camera's pose in link6 from the reference tags of tags.yaml, seen from several arm poses"
                     if hand_eye else "a camera's pose in link_base from the reference tags of tags.yaml"))
    parser.add_argument("--camera", default=camera, help="camera name (camera_calibration.yaml, cameras.yaml)")
    parser.add_argument("--file", type=Path, default=None, help="calibration file (default hardware_config/config/"
                                                                "camera_calibration.yaml)")
    parser.add_argument("--tags-file", type=Path, default=None, help="tag layout (default hardware_config/config/tags.yaml)")
    parser.add_argument("--sim", action="store_true", help="render the MuJoCo twin's camera (no ROS)")
    parser.add_argument("--size", type=int, default=1600 if not hand_eye else 800,
                        help="--sim: rendered width = height [px]")
    parser.add_argument("--image-topic", default="", help=f"'' = /camera/<camera>/image_raw")
    parser.add_argument("--camera-info-topic", default="", help="'' = the image topic's sibling camera_info")
    parser.add_argument("--intrinsics-from-file", action="store_true",
                        help="take the intrinsics from the calibration file (a camera without camera_info)")
    if hand_eye:
        parser.add_argument("--views", type=int, default=6, help="arm poses to take a frame from")
        parser.add_argument("--min-views", type=int, default=3, help="views that must see a reference tag")
        parser.add_argument("--still", type=float, default=0.5, help="s the joints must stand still before a view")
    else:
        parser.add_argument("--frames", type=int, default=10, help="frames of the still camera pooled")
    parser.add_argument("--timeout", type=float, default=300.0 if hand_eye else 20.0)
    parser.add_argument("--min-tags", type=int, default=3)
    parser.add_argument("--max-rms", type=float, default=2.0, help="largest accepted reprojection error [px]")
    parser.add_argument("--dry-run", action="store_true", help="print the fit, write nothing")
    args = parser.parse_args(argv)

    from causeway_core.camera_calibration import (FIXED_PARENT, FLANGE_PARENT, CalibrationError,
                                                  CameraCalibration, load_camera_calibration, solve_camera_pose,
                                                  write_camera_calibration)
    from causeway_core.tags import TagError, detect_tags, load_tag_layout, transform

    prog = f"causeway calibrate {verb}"
    path = args.file or _default_file()
    image_topic = args.image_topic or f"/camera/{args.camera}/image_raw"
    try:
        layout = load_tag_layout(args.tags_file)
        cameras = load_camera_calibration(path) if path.exists() else {}
    except (TagError, CalibrationError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    try:
        joints = None
        if args.sim:
            if hand_eye:
                images, joints, K, D, size = sim_views(args.size, args.camera)
            else:
                images, K, D, size = sim_frames(args.size, args.camera)
        else:
            info_topic = None if args.intrinsics_from_file else (
                args.camera_info_topic or image_topic.rsplit("/", 1)[0] + "/camera_info")
            if hand_eye:
                images, joints, K, D, size = live_views(image_topic, info_topic, args.views, args.timeout, args.still)
            else:
                images, K, D, size = live_frames(image_topic, info_topic, args.frames, args.timeout)
            if not images:
                print(f"{prog}: no {'view' if hand_eye else 'image'} on {image_topic} within {args.timeout:.0f} s"
                      + (" (a view needs /joint_states and the arm held still)" if hand_eye else ""), file=sys.stderr)
                return 1
            if K is None:
                if args.camera not in cameras:
                    print(f"{prog}: no camera_info on {info_topic} and no intrinsics for "
                          f"{args.camera!r} in {path}", file=sys.stderr)
                    return 1
                c = cameras[args.camera]
                if (c.width, c.height) != size:
                    print(f"{prog}: {path}'s intrinsics are for {c.width}x{c.height}, "
                          f"the images are {size[0]}x{size[1]}", file=sys.stderr)
                    return 1
                K, D = c.K, c.D
        parent_poses = None
        if hand_eye:
            from causeway_core.kinematics import XArm6Kinematics

            kin = XArm6Kinematics()
            parent_poses = [transform(*kin.frame_pose(q, FLANGE_PARENT)) for q in joints]
        fit = solve_camera_pose([detect_tags(img, layout.family) for img in images], layout, K, D,
                                min_tags=args.min_tags, max_rms_px=args.max_rms, parent_poses=parent_poses,
                                min_frames=args.min_views if hand_eye else 1)
    except (CalibrationError, ValueError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 1
    parent = FLANGE_PARENT if hand_eye else FIXED_PARENT
    source = f"the MuJoCo twin (--sim, {size[0]} px)" if args.sim else f"{image_topic} ({size[0]}x{size[1]} px)"
    entry = CameraCalibration(args.camera, parent, fit.pose, size[0], size[1], np.asarray(K, dtype=float),
                              np.zeros(5) if D is None else np.asarray(D, dtype=float).reshape(-1)[:5], fit.rms_px,
                              f"causeway calibrate {verb}, {source}, {fit.frames} frame(s), {time.strftime('%Y-%m-%d')}")
    print(f"{args.camera}: position {np.round(fit.pose[:3, 3], 4).tolist()} m ({parent}), reprojection "
          f"{fit.rms_px:.3f} px (worst frame {fit.worst_frame_rms_px:.3f} px) over reference tags {list(fit.tags)} "
          f"in {fit.frames} frame(s)")
    if args.dry_run:
        return 0
    cameras[args.camera] = entry
    write_camera_calibration(path, cameras)
    print(f"written to {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("extrinsics", "hand-eye"):
        print("usage: causeway calibrate extrinsics [--camera front] [--sim | --image-topic T] [--file F]\n"
              "       causeway calibrate hand-eye [--camera wrist] [--sim | --image-topic T] [--views N] [--file F]",
              file=sys.stderr)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    return calibrate(argv[0], argv[1:])


if __name__ == "__main__":
    sys.exit(main())
