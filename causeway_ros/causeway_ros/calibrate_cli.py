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

Refused (exit 1, nothing written) with fewer than ``--min-tags`` distinct reference tags seen or a
reprojection error above ``--max-rms`` px: a reference tag moved, its size or pose is wrong in
tags.yaml, or the intrinsics do not belong to the stream.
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
    if info:
        K = np.asarray(info[-1].k, dtype=float).reshape(3, 3)
        D = np.asarray(info[-1].d, dtype=float) if len(info[-1].d) else None
        if (int(info[-1].width), int(info[-1].height)) != size:
            raise ValueError(f"camera_info is for {info[-1].width}x{info[-1].height}, the images are {size}")
        return grays, K, D, size
    return grays, None, None, size


def extrinsics(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="causeway calibrate extrinsics",
                                     description="a camera's pose in link_base from the reference tags of tags.yaml")
    parser.add_argument("--camera", default="front", help="camera name (camera_calibration.yaml, cameras.yaml)")
    parser.add_argument("--file", type=Path, default=None, help="calibration file (default hardware_config/config/"
                                                                "camera_calibration.yaml)")
    parser.add_argument("--tags-file", type=Path, default=None, help="tag layout (default hardware_config/config/tags.yaml)")
    parser.add_argument("--sim", action="store_true", help="render the MuJoCo twin's camera (no ROS)")
    parser.add_argument("--size", type=int, default=1600, help="--sim: rendered width = height [px]")
    parser.add_argument("--image-topic", default="/camera/front/image_raw")
    parser.add_argument("--camera-info-topic", default="", help="'' = the image topic's sibling camera_info")
    parser.add_argument("--intrinsics-from-file", action="store_true",
                        help="take the intrinsics from the calibration file (a camera without camera_info)")
    parser.add_argument("--frames", type=int, default=10, help="frames of the still camera pooled")
    parser.add_argument("--timeout", type=float, default=20.0)
    parser.add_argument("--min-tags", type=int, default=3)
    parser.add_argument("--max-rms", type=float, default=2.0, help="largest accepted reprojection error [px]")
    parser.add_argument("--dry-run", action="store_true", help="print the fit, write nothing")
    args = parser.parse_args(argv)

    from causeway_core.camera_calibration import (HEADER, CalibrationError, CameraCalibration,
                                                  load_camera_calibration, solve_camera_pose,
                                                  write_camera_calibration)
    from causeway_core.tags import TagError, detect_tags, load_tag_layout

    path = args.file or _default_file()
    try:
        layout = load_tag_layout(args.tags_file)
        cameras = load_camera_calibration(path) if path.exists() else {}
    except (TagError, CalibrationError) as exc:
        print(f"causeway calibrate extrinsics: {exc}", file=sys.stderr)
        return 2
    try:
        if args.sim:
            images, K, D, size = sim_frames(args.size, args.camera)
        else:
            info_topic = None if args.intrinsics_from_file else (
                args.camera_info_topic or args.image_topic.rsplit("/", 1)[0] + "/camera_info")
            images, K, D, size = live_frames(args.image_topic, info_topic, args.frames, args.timeout)
            if not images:
                print(f"causeway calibrate extrinsics: no image on {args.image_topic} within {args.timeout:.0f} s",
                      file=sys.stderr)
                return 1
            if K is None:
                if args.camera not in cameras:
                    print(f"causeway calibrate extrinsics: no camera_info on {info_topic} and no intrinsics for "
                          f"{args.camera!r} in {path}", file=sys.stderr)
                    return 1
                c = cameras[args.camera]
                if (c.width, c.height) != size:
                    print(f"causeway calibrate extrinsics: {path}'s intrinsics are for {c.width}x{c.height}, "
                          f"the images are {size[0]}x{size[1]}", file=sys.stderr)
                    return 1
                K, D = c.K, c.D
        fit = solve_camera_pose([detect_tags(img, layout.family) for img in images], layout, K, D,
                                min_tags=args.min_tags, max_rms_px=args.max_rms)
    except (CalibrationError, ValueError) as exc:
        print(f"causeway calibrate extrinsics: {exc}", file=sys.stderr)
        return 1
    entry = CameraCalibration(args.camera, "link_base", fit.pose, size[0], size[1], np.asarray(K, dtype=float),
                              np.zeros(5) if D is None else np.asarray(D, dtype=float).reshape(-1)[:5], fit.rms_px)
    print(f"{args.camera}: position {np.round(fit.pose[:3, 3], 4).tolist()} m (link_base), reprojection "
          f"{fit.rms_px:.3f} px over reference tags {list(fit.tags)}")
    if args.dry_run:
        return 0
    cameras[args.camera] = entry
    source = f"the MuJoCo twin (--sim, {size[0]} px)" if args.sim else f"{args.image_topic} ({size[0]}x{size[1]} px)"
    write_camera_calibration(path, cameras, HEADER + f"# {args.camera}: from {source}, "
                                                      f"{time.strftime('%Y-%m-%d')}.\n")
    print(f"written to {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "extrinsics":
        print("usage: causeway calibrate extrinsics [--camera front] [--sim | --image-topic T] [--file F]",
              file=sys.stderr)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    return extrinsics(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
