"""``causeway bag to-lerobot RUNS… --out DATASET``: recorded runs → a LeRobotDataset v3.

For demonstrations recorded with this stack (teleoperation on the robot, or the sim), to fine-tune
a policy with LeRobot and bundle it (``causeway bundle``). The layout is
:mod:`causeway_core.dataset_format`'s, the one ``causeway collect`` writes. Each run's bag (the run
folder's ``bag/``, or a bag folder / ``.mcap`` file; read with :mod:`.reader`) gives one episode per
``/causeway/instruction`` (the instruction is the episode's task; what comes before the first one
is not a demonstration). An episode is sampled at ``fps`` on the bag's clock (log time), from its
first ``/joint_states`` after the instruction to the next instruction or the end of the bag; at
each tick the newest message of each topic:

* ``observation.state``: joint1..6, drive_joint, closure of ``/joint_states`` (measured);
* ``observation.ee_pose``: FK of the measured joints (``XArm6Kinematics``, the controller's model);
* ``observation.object_poses``: the newest ``/causeway/objects`` (every run must record the six
  library objects; with ``--no-objects`` the feature is left out and ``causeway bundle`` then needs
  ``--scene``);
* ``observation.images.<camera>``: the newest ``/camera/<camera>/image_raw`` (``--no-images``: none);
* ``action``: what the arm did in the tick — the TCP's motion to the next tick's measured pose
  (dp; dr with R⁺ = Exp(dr)·R, world frame) and the commanded closure
  (``/xarm_gripper_traj_controller/joint_trajectory``'s newest, else the next tick's measured one).
  An episode's last tick has no next pose and is not written.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

JOINT_STATES = "/joint_states"
OBJECTS = "/causeway/objects"
INSTRUCTION = "/causeway/instruction"
GRIPPER_COMMAND = "/xarm_gripper_traj_controller/joint_trajectory"


def camera_topic(camera: str) -> str:
    return f"/camera/{camera}/image_raw"


@dataclass
class ConversionReport:
    episodes: list[dict] = field(default_factory=list)  # run, task, frames, start/end (s, bag clock)

    @property
    def frames(self) -> int:
        return sum(e["frames"] for e in self.episodes)


def _bag_of(run: Path) -> Path:
    return run / "bag" if (run / "bag").is_dir() else run


class _Stream:
    """(log time ns, value) of one topic, in time order; ``at(t)``: the newest at or before t."""

    def __init__(self) -> None:
        self.times: list[int] = []
        self.values: list = []

    def add(self, t: int, value) -> None:
        self.times.append(t)
        self.values.append(value)

    def at(self, t: int):
        i = bisect.bisect_right(self.times, t) - 1
        return None if i < 0 else self.values[i]


def read_run(run: Path, cameras: Sequence[str]) -> dict[str, _Stream]:
    """The run's topics this conversion uses, decoded (raw CDR → arrays) by :mod:`.reader`."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory

    from causeway_msgs.msg import ObjectPoses
    from causeway_ros import ros_conversions as conv

    from .reader import iter_messages, resolve_files

    files = resolve_files(_bag_of(run))
    kinds = {JOINT_STATES: JointState, OBJECTS: ObjectPoses, INSTRUCTION: String, GRIPPER_COMMAND: JointTrajectory,
             **{camera_topic(c): Image for c in cameras}}
    streams = {topic: _Stream() for topic in kinds}
    for rec in iter_messages(files, list(kinds)):
        msg = deserialize_message(rec.data, kinds[rec.topic])
        if rec.topic == JOINT_STATES:
            try:
                q, closure = conv.joint_state_arrays(msg)
            except ValueError:
                continue  # a JointState without the arm (another publisher's): not this stream
            value = (q, closure)
        elif rec.topic == OBJECTS:
            value = {str(n): (np.array([p.position.x, p.position.y, p.position.z]),
                              np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]))
                     for n, p in zip(msg.names, msg.poses)}
        elif rec.topic == INSTRUCTION:
            value = msg.data
        elif rec.topic == GRIPPER_COMMAND:
            if not msg.points or list(msg.joint_names) != [conv.GRIPPER_JOINT]:
                continue
            value = float(msg.points[-1].positions[0]) / conv.DRIVE_JOINT_CLOSED
        else:
            value = conv.image_array(msg)
        streams[rec.topic].add(rec.log_time_ns, value)
    return streams


def episodes_of(streams: dict[str, _Stream], fps: float) -> list[tuple[str, list[int]]]:
    """(instruction, tick times ns) per instruction: from the first joint state after it, every
    1/fps, up to the next instruction or the last joint state."""
    joints = streams[JOINT_STATES].times
    if not joints:
        return []
    instr = streams[INSTRUCTION]
    period = int(round(1e9 / fps))
    out = []
    for k, (t0, text) in enumerate(zip(instr.times, instr.values)):
        t_end = instr.times[k + 1] if k + 1 < len(instr.times) else joints[-1] + 1
        first = bisect.bisect_left(joints, t0)
        if first >= len(joints) or joints[first] >= t_end:
            continue
        start = joints[first]
        ticks = list(range(start, min(t_end, joints[-1] + 1), period))
        out.append((text, ticks))
    return out


def convert(runs: Sequence[str | Path], out: str | Path, repo_id: str = "causeway/recorded", fps: float = 10.0,
            cameras: Sequence[str] = ("front", "wrist"), images: bool = True, video: bool = True,
            objects: bool = True, min_frames: int = 2) -> ConversionReport:
    """Write the runs' episodes to a new LeRobotDataset at ``out`` (module docstring)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from causeway_core.dataset_format import OBJECT_NAMES, dataset_features, make_frame
    from causeway_core.geometry import quat_xyzw_from_matrix, so3_log
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_ros.ros_conversions import DRIVE_JOINT_CLOSED

    out = Path(out)
    if out.exists():
        raise ValueError(f"{out} exists; choose a new --out")
    cameras = tuple(cameras) if images else ()
    kin = XArm6Kinematics()
    plans = []  # (run, streams, episodes)
    shape = None
    for run in map(Path, runs):
        streams = read_run(run, cameras)
        if not streams[JOINT_STATES].times:
            raise ValueError(f"{run}: no {JOINT_STATES} with joint1..joint6 and drive_joint")
        if not streams[INSTRUCTION].times:
            raise ValueError(f"{run}: no {INSTRUCTION}: a run's episodes are its instructions")
        for cam in cameras:
            if not streams[camera_topic(cam)].times:
                raise ValueError(f"{run}: no images on {camera_topic(cam)} (--no-images converts without cameras)")
            img = streams[camera_topic(cam)].values[0]
            if shape is None:
                shape = img.shape
            elif img.shape != shape:
                raise ValueError(f"{run}: {camera_topic(cam)} is {img.shape[1]}x{img.shape[0]}, other cameras/runs "
                                 f"{shape[1]}x{shape[0]}: one dataset has one image size")
        if objects and not streams[OBJECTS].values:
            raise ValueError(f"{run}: no {OBJECTS} (--no-objects converts without them; bundle with --scene)")
        plans.append((run, streams, episodes_of(streams, fps)))
    if not any(eps for _, _, eps in plans):
        raise ValueError("no episode: no joint states after any instruction")
    h, w = (shape[0], shape[1]) if shape is not None else (224, 224)
    features = dataset_features(bool(cameras), width=w, height=h, video=video, cameras=cameras, object_poses=objects)
    ds = LeRobotDataset.create(repo_id=repo_id, fps=int(round(fps)), root=out, robot_type="xarm6",
                               features=features, use_videos=video and bool(cameras))
    report = ConversionReport()
    for run, streams, episodes in plans:
        required = [streams[JOINT_STATES], *(streams[camera_topic(c)] for c in cameras),
                    *([streams[OBJECTS]] if objects else [])]
        for text, ticks in episodes:
            # Start where every input has a message (never a pose or an image from later in the run).
            ticks = [t for t in ticks if all(s.times and s.times[0] <= t for s in required)]
            joint = [streams[JOINT_STATES].at(t) for t in ticks]
            poses = [kin.fk(q) for q, _ in joint]
            n = len(ticks) - 1  # the last tick has no next pose: no action
            if n < min_frames:
                continue
            for k in range(n):
                t = ticks[k]
                q, closure = joint[k]
                (p, R), (p1, R1) = poses[k], poses[k + 1]
                cmd = streams[GRIPPER_COMMAND].at(ticks[k + 1] - 1)  # the command that drove this tick
                g = float(np.clip(cmd if cmd is not None else joint[k + 1][1], 0.0, 1.0))
                action = np.concatenate([p1 - p, so3_log(R1 @ R.T), [g]])
                state = np.concatenate([q, [closure * DRIVE_JOINT_CLOSED, closure]])
                ee = np.concatenate([p, quat_xyzw_from_matrix(R)])
                objs = streams[OBJECTS].at(t) if objects else None
                if objs is not None and not set(OBJECT_NAMES) <= set(objs):
                    raise ValueError(f"{run}: {OBJECTS} at {t * 1e-9:.3f} s has no pose for "
                                     f"{sorted(set(OBJECT_NAMES) - set(objs))}")
                imgs = {cam: streams[camera_topic(cam)].at(t) for cam in cameras}
                ds.add_frame(make_frame(state, ee, objs, action, text, imgs or None))
            ds.save_episode()
            report.episodes.append({"run": str(run), "task": text, "frames": n,
                                    "start_s": ticks[0] * 1e-9, "end_s": ticks[n] * 1e-9})
    ds.finalize()
    return report
