"""Message ↔ core conversions (no node state). Joint names and units per DESIGN.md §4, §6."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from sensor_msgs.msg import Image, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
GRIPPER_JOINT = "drive_joint"
DRIVE_JOINT_CLOSED = 0.85  # rad at full closure (closure 1.0)


def stamp_seconds(stamp) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def joint_state_arrays(msg: JointState) -> tuple[np.ndarray, float]:
    """(arm joints (6,) rad in joint1..joint6 order, gripper closure in [0, 1]) from a JointState."""
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [j for j in (*ARM_JOINTS, GRIPPER_JOINT) if j not in index]
    if missing:
        raise ValueError(f"JointState lacks {missing}")
    if len(msg.position) != len(msg.name):
        raise ValueError("JointState position and name lengths differ")
    q = np.array([msg.position[index[j]] for j in ARM_JOINTS], dtype=float)
    closure = float(msg.position[index[GRIPPER_JOINT]]) / DRIVE_JOINT_CLOSED
    return q, closure


def image_array(msg: Image) -> np.ndarray:
    """uint8 (H, W, 3) RGB from an rgb8/bgr8 Image; anything else is an error."""
    if msg.encoding not in ("rgb8", "bgr8"):
        raise ValueError(f"unsupported image encoding {msg.encoding!r} (need rgb8)")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if step < 3 * w or data.size < step * h:
        raise ValueError(f"image buffer of {data.size} bytes too small for {w}x{h} step {step}")
    img = data[: step * h].reshape(h, step)[:, : 3 * w].reshape(h, w, 3)
    return img[..., ::-1].copy() if msg.encoding == "bgr8" else img.copy()


def _duration(seconds: float) -> Duration:
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def arm_trajectory(q_target, seconds: float) -> JointTrajectory:
    """One-point trajectory to ``q_target`` (rad) reached ``seconds`` from now (JTC semantics)."""
    msg = JointTrajectory()
    msg.joint_names = list(ARM_JOINTS)
    pt = JointTrajectoryPoint()
    pt.positions = [float(x) for x in q_target]
    pt.time_from_start = _duration(seconds)
    msg.points = [pt]
    return msg


def gripper_trajectory(closure: float, seconds: float) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = [GRIPPER_JOINT]
    pt = JointTrajectoryPoint()
    pt.positions = [float(np.clip(closure, 0.0, 1.0)) * DRIVE_JOINT_CLOSED]
    pt.time_from_start = _duration(seconds)
    msg.points = [pt]
    return msg


def hold_trajectory(q_measured, seconds: float) -> JointTrajectory:
    """Stop and hold: a one-point arm trajectory to the measured joints (rad), reached ``seconds``
    from now. Jazzy's JointTrajectoryController discards an empty trajectory ("Empty trajectory
    received."), so holding is a trajectory that ends where the arm is."""
    q = np.asarray(q_measured, dtype=float).reshape(-1)
    if q.shape != (len(ARM_JOINTS),) or not np.all(np.isfinite(q)):
        raise ValueError(f"hold needs {len(ARM_JOINTS)} finite measured joint positions, got {q_measured}")
    return arm_trajectory(q, seconds)
