"""The ``causeway scene`` verb: the cell's scene file (``causeway_core.scene``).

- ``causeway scene teach OBJECT [--file F]``: touch the object with the TCP (jog or hand-guide the
  arm), then run this: it reads the *measured* joints from ``/joint_states`` (``--samples`` of
  them, refused while the TCP moves more than ``--max-motion`` between them), computes the TCP
  position by FK on the URDF (``XArm6Kinematics``) and writes it as OBJECT's position in F
  (default ``hardware_config/config/scene.yaml``), keeping the other objects and OBJECT's
  orientation. The new file is checked like any scene file before it replaces the old one.
- ``causeway scene check [F]``: load F with the scene publisher's checks and list its objects.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def _default_file() -> Path:
    from causeway_core.paths import hardware_config_dir

    return hardware_config_dir() / "config" / "scene.yaml"


def measured_joints(samples: int, timeout: float) -> list[np.ndarray]:
    """``samples`` consecutive arm joint vectors from /joint_states (joint1..joint6 by name)."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from causeway_ros import ros_conversions as conv

    got: list[np.ndarray] = []

    def on_joint_state(msg: JointState) -> None:
        try:
            q, _ = conv.joint_state_arrays(msg)
        except ValueError:
            return
        if np.all(np.isfinite(q)):
            got.append(np.asarray(q, dtype=float))

    from causeway_ros.security import operator_init_args

    rclpy.init(args=operator_init_args())
    node = rclpy.create_node("causeway_scene_teach")
    try:
        node.create_subscription(JointState, "/joint_states", on_joint_state, qos_profile_sensor_data)
        deadline = time.monotonic() + timeout
        while len(got) < samples and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return got[:samples]


def teach(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="causeway scene teach",
                                     description="write OBJECT's position from the TCP touching it (FK of /joint_states)")
    parser.add_argument("object", help="object name of the task library (tasks.yaml)")
    parser.add_argument("--file", type=Path, default=None, help="scene file (default hardware_config/config/scene.yaml)")
    parser.add_argument("--samples", type=int, default=10, help="joint states averaged")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the joint states")
    parser.add_argument("--max-motion", type=float, default=0.001, metavar="M",
                        help="refuse when the TCP moves more than M metres over the samples (default 1 mm)")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error("--samples must be >= 1")

    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.scene import SceneError, library_objects, taught, write_scene

    path = args.file or _default_file()
    if args.object not in library_objects():
        print(f"causeway scene teach: unknown object {args.object!r}; the task library's objects are "
              f"{list(library_objects())}", file=sys.stderr)
        return 2
    qs = measured_joints(args.samples, args.timeout)
    if len(qs) < args.samples:
        print(f"causeway scene teach: {len(qs)} of {args.samples} /joint_states within {args.timeout:.0f} s "
              "(is the driver or sim_node running, same ROS_DOMAIN_ID?)", file=sys.stderr)
        return 1
    kin = XArm6Kinematics()
    tcp = np.stack([kin.fk(q)[0] for q in qs])
    motion = float(np.max(np.linalg.norm(tcp - tcp[0], axis=1)))
    if motion > args.max_motion:
        print(f"causeway scene teach: the TCP moved {1000 * motion:.1f} mm over {len(qs)} joint states "
              f"(limit {1000 * args.max_motion:.1f} mm): hold the arm still", file=sys.stderr)
        return 1
    position = kin.fk(np.mean(np.stack(qs), axis=0))[0]
    try:
        objects = taught(path, args.object, position)
    except SceneError as exc:
        print(f"causeway scene teach: {exc}", file=sys.stderr)
        return 2
    write_scene(path, objects)
    print(f"{args.object}: position {np.round(position, 4).tolist()} m (link_base) written to {path}")
    return 0


def check(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="causeway scene check", description="check a scene file")
    parser.add_argument("file", type=Path, nargs="?", default=None)
    args = parser.parse_args(argv)
    from causeway_core.scene import SceneError, load_scene

    path = args.file or _default_file()
    try:
        scene = load_scene(path)
    except SceneError as exc:
        print(f"causeway scene check: {exc}", file=sys.stderr)
        return 2
    for name, obj in scene.objects.items():
        print(f"{name:8s} p {np.round(obj.position, 4).tolist()} m  q {np.round(obj.orientation, 4).tolist()}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    actions = {"teach": teach, "check": check}
    if not argv or argv[0] not in actions:
        print("usage: causeway scene {teach OBJECT [--file F] | check [F]}", file=sys.stderr)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    return actions[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
