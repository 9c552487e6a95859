"""Demonstrations from a LeRobotDataset v3 on disk → :class:`causeway_core.state.Demonstration`.

Reads only the tabular part (parquet: state, EE pose, object poses, action, task) — no video
decoding — of a dataset with the features ``sim_bridge.collect`` records (the same ones a
teleoperated xArm dataset must carry for Causeway's T* and S_B(g)):

* ``observation.ee_pose`` (7,): TCP position (m) + quaternion (x, y, z, w), ``link_base``;
* ``observation.state`` (8,): joints (6), drive_joint, gripper closure (last entry, 0…1);
* ``observation.object_poses`` (7·n,): per object p (3) + quaternion (4), names ``<obj>.x`` …;
* ``action`` (7,): the last entry is the commanded closure;
* the episode's task string, matched to the task library.

A dataset recorded on the real xArm (LeRobot's own recording, or ``causeway bag to-lerobot``) may
carry ``observation.state`` and ``action`` only. Then:

* without ``observation.ee_pose`` the TCP pose is FK of joint1…joint6 of the state on the URDF
  (:class:`causeway_core.kinematics.XArm6Kinematics`, the same model the controller runs);
* without ``observation.object_poses`` the object positions come from a scene file
  (``scene=``, :mod:`causeway_core.scene`: the recording session's calibrated poses, constant over
  an episode), with per-episode ``overrides=`` for objects moved between episodes. A dataset that
  records object poses uses them; a scene file for it is refused (two sources for one fact).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from causeway_core.geometry import matrix_from_quat_xyzw
from causeway_core.state import Demonstration
from causeway_core.tasks import TaskLibrary


REQUIRED = ("observation.state", "action")
OPTIONAL = ("observation.ee_pose", "observation.object_poses")


def _read_table(root: Path, features):
    import pyarrow.parquet as pq

    files = sorted((root / "data").glob("chunk-*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"{root} has no data/chunk-*/*.parquet: not a LeRobotDataset v3 folder")
    cols = ["episode_index", "frame_index", "task_index", *REQUIRED, *(f for f in OPTIONAL if f in features)]
    tables = [pq.read_table(f, columns=cols) for f in files]
    import pyarrow as pa

    return pa.concat_tables(tables)


def _joint_columns(features) -> list[int]:
    """Indices of joint1..joint6 in observation.state (by name when named, else the first six)."""
    names = list(features["observation.state"].get("names") or [])
    joints = [f"joint{i}" for i in range(1, 7)]
    if all(j in names for j in joints):
        return [names.index(j) for j in joints]
    return list(range(6))


def fk_poses(kinematics, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TCP positions (T, 3) and rotations (T, 3, 3) of joint rows (T, 6)."""
    poses = [kinematics.fk(q) for q in joints]
    return np.stack([p for p, _ in poses]), np.stack([R for _, R in poses])


def load_demonstrations(root: str | Path, library: TaskLibrary, scene=None, overrides=None,
                        kinematics=None) -> list[Demonstration]:
    """All episodes of the dataset at ``root`` as Demonstrations (task names from the library).

    ``scene``: a :class:`causeway_core.scene.Scene` or a scene file's path, for a dataset without
    ``observation.object_poses``; ``overrides``: {episode index: {object: ObjectPose}} or an
    overrides file's path. ``kinematics``: the FK model for a dataset without ``observation.ee_pose``
    (default: the URDF's)."""
    import pyarrow.parquet as pq

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    features = info["features"]
    missing = [f for f in REQUIRED if f not in features]
    if missing:
        raise ValueError(f"{root}: the dataset has no {missing} (meta/info.json features)")
    recorded_objects = "observation.object_poses" in features
    if recorded_objects and (scene is not None or overrides is not None):
        raise ValueError(f"{root} records observation.object_poses; a scene file would be a second source for "
                         "them (drop --scene)")
    if not recorded_objects and scene is None:
        raise ValueError(f"{root} has no observation.object_poses (a dataset recorded on the robot): give the "
                         "recording session's scene file (--scene hardware_config/config/<scene>.yaml)")
    if recorded_objects:
        names = features["observation.object_poses"]["names"]
        objects = [n[: -len(".x")] for n in names if n.endswith(".x")]
    else:
        from causeway_core.scene import load_overrides, load_scene

        scene = scene if hasattr(scene, "objects") else load_scene(scene, library)
        overrides = {} if overrides is None else (
            overrides if isinstance(overrides, dict) else load_overrides(overrides, library))
    if "observation.ee_pose" not in features and kinematics is None:
        from causeway_core.kinematics import XArm6Kinematics

        kinematics = XArm6Kinematics()
    joint_cols = _joint_columns(features)
    tasks = pq.read_table(root / "meta" / "tasks.parquet").to_pandas()
    if "task" not in tasks.columns:
        tasks = tasks.reset_index()
    task_text = dict(zip(tasks["task_index"], tasks["task"]))

    table = _read_table(root, features).to_pandas()
    unknown_episodes = sorted(set(overrides or {}) - set(int(e) for e in table["episode_index"].unique())) \
        if not recorded_objects else []
    if unknown_episodes:
        raise ValueError(f"scene overrides name episodes {unknown_episodes} that {root} does not have")
    demos = []
    for ep, frames in table.groupby("episode_index", sort=True):
        frames = frames.sort_values("frame_index")
        texts = {task_text[int(t)] for t in frames["task_index"]}
        if len(texts) != 1:
            raise ValueError(f"episode {ep} has several task strings {sorted(texts)}")
        text = texts.pop()
        spec = library.match(text)
        if spec is None:
            raise ValueError(f"episode {ep}: task {text!r} is not in the task library")
        state = np.stack(frames["observation.state"].to_numpy()).astype(float)
        action = np.stack(frames["action"].to_numpy()).astype(float)
        if "observation.ee_pose" in features:
            ee = np.stack(frames["observation.ee_pose"].to_numpy()).astype(float)
            ee_pos, rot = ee[:, :3], np.stack([matrix_from_quat_xyzw(q) for q in ee[:, 3:7]])
        else:
            ee_pos, rot = fk_poses(kinematics, state[:, joint_cols])
        T = len(frames)
        if recorded_objects:
            poses = np.stack(frames["observation.object_poses"].to_numpy()).astype(float)
            object_pos = {name: poses[:, 7 * i: 7 * i + 3] for i, name in enumerate(objects)}
        else:
            placed = {**scene.objects, **overrides.get(int(ep), {})}
            absent = [n for n in (spec.manipulated_object, spec.destination) if n and n not in placed]
            if absent:
                raise ValueError(f"episode {ep} ({spec.name}): the scene file has no pose for {absent}")
            object_pos = {name: np.tile(pose.position, (T, 1)) for name, pose in placed.items()}
        demos.append(
            Demonstration(
                task=spec.name,
                ee_pos=ee_pos,
                ee_rot=rot,
                gripper=np.clip(state[:, -1], 0.0, 1.0),
                gripper_cmd=np.clip(action[:, 6], 0.0, 1.0),
                object_pos=object_pos,
            )
        )
    if not demos:
        raise ValueError(f"{root}: no episodes")
    return demos
