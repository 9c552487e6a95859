"""Demonstrations from a LeRobotDataset v3 on disk → :class:`causeway_core.state.Demonstration`.

Reads only the tabular part (parquet: state, EE pose, object poses, action, task) — no video
decoding — of a dataset with the features ``sim_bridge.collect`` records (the same ones a
teleoperated xArm dataset must carry for Causeway's T* and S_B(g)):

* ``observation.ee_pose`` (7,): TCP position (m) + quaternion (x, y, z, w), ``link_base``;
* ``observation.state`` (8,): joints (6), drive_joint, gripper closure (last entry, 0…1);
* ``observation.object_poses`` (7·n,): per object p (3) + quaternion (4), names ``<obj>.x`` …;
* ``action`` (7,): the last entry is the commanded closure;
* the episode's task string, matched to the task library.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from causeway_core.geometry import matrix_from_quat_xyzw
from causeway_core.state import Demonstration
from causeway_core.tasks import TaskLibrary


def _read_table(root: Path):
    import pyarrow.parquet as pq

    files = sorted((root / "data").glob("chunk-*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"{root} has no data/chunk-*/*.parquet: not a LeRobotDataset v3 folder")
    cols = ["episode_index", "frame_index", "task_index", "observation.state", "observation.ee_pose",
            "observation.object_poses", "action"]
    tables = [pq.read_table(f, columns=cols) for f in files]
    import pyarrow as pa

    return pa.concat_tables(tables)


def load_demonstrations(root: str | Path, library: TaskLibrary) -> list[Demonstration]:
    """All episodes of the dataset at ``root`` as Demonstrations (task names from the library)."""
    import pyarrow.parquet as pq

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    names = info["features"]["observation.object_poses"]["names"]
    objects = [n[: -len(".x")] for n in names if n.endswith(".x")]
    tasks = pq.read_table(root / "meta" / "tasks.parquet").to_pandas()
    if "task" not in tasks.columns:
        tasks = tasks.reset_index()
    task_text = dict(zip(tasks["task_index"], tasks["task"]))

    table = _read_table(root).to_pandas()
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
        ee = np.stack(frames["observation.ee_pose"].to_numpy()).astype(float)
        state = np.stack(frames["observation.state"].to_numpy()).astype(float)
        action = np.stack(frames["action"].to_numpy()).astype(float)
        poses = np.stack(frames["observation.object_poses"].to_numpy()).astype(float)
        rot = np.stack([matrix_from_quat_xyzw(q) for q in ee[:, 3:7]])
        demos.append(
            Demonstration(
                task=spec.name,
                ee_pos=ee[:, :3],
                ee_rot=rot,
                gripper=np.clip(state[:, -1], 0.0, 1.0),
                gripper_cmd=np.clip(action[:, 6], 0.0, 1.0),
                object_pos={name: poses[:, 7 * i: 7 * i + 3] for i, name in enumerate(objects)},
            )
        )
    if not demos:
        raise ValueError(f"{root}: no episodes")
    return demos
