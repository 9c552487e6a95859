"""The LeRobotDataset v3 layout Causeway records and reads (DESIGN.md §6: demos on local disk).

One definition for every writer — ``causeway collect`` (the sim's scripted expert,
``sim_bridge.collect``) and ``causeway bag to-lerobot`` (recorded runs of the robot or the sim,
``causeway_ros.bag.to_lerobot``) — and for the reader, ``causeway_core.demos``:

  observation.images.<camera>  (H, W, 3) uint8 (video, or PNG frames)
  observation.state        (8,)  joint1..6, drive_joint (rad), gripper closure [0, 1]
  observation.ee_pose      (7,)  TCP p (m) + quaternion (x, y, z, w) in link_base
  observation.object_poses (42,) for button, bowl, plate, shelf, corn, drawer: p (3) + quat xyzw (4)
  action                   (7,)  [dx, dy, dz, drx, dry, drz, g] (DESIGN.md §6)
  task                     the instruction string
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

STATE_NAMES = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "drive_joint", "gripper"]
EE_POSE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw"]
ACTION_NAMES = ["dx", "dy", "dz", "drx", "dry", "drz", "g"]
#: The task library's objects (tasks.yaml), in the order of observation.object_poses.
OBJECT_NAMES = ("button", "bowl", "plate", "shelf", "corn", "drawer")
OBJECT_POSE_NAMES = [f"{o}.{k}" for o in OBJECT_NAMES for k in EE_POSE_NAMES]
CAMERAS = ("front", "wrist")


def dataset_features(render: bool, width: int = 224, height: int = 224, video: bool = True,
                     cameras: Sequence[str] = CAMERAS, object_poses: bool = True) -> dict:
    feats = {
        "observation.state": {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
        "observation.ee_pose": {"dtype": "float32", "shape": (7,), "names": EE_POSE_NAMES},
        "observation.object_poses": {"dtype": "float32", "shape": (len(OBJECT_POSE_NAMES),),
                                     "names": OBJECT_POSE_NAMES},
        "action": {"dtype": "float32", "shape": (7,), "names": ACTION_NAMES},
    }
    if not object_poses:
        del feats["observation.object_poses"]
    if render:
        for cam in cameras:
            feats[f"observation.images.{cam}"] = {
                "dtype": "video" if video else "image",
                "shape": (height, width, 3),
                "names": ["height", "width", "channels"],
            }
    return feats


def make_frame(state, ee_pose, objects: Mapping[str, tuple] | None, action, task: str,
               images: Mapping[str, np.ndarray] | None = None) -> dict:
    """One ``LeRobotDataset.add_frame`` dict. ``state`` (8,), ``ee_pose`` (7,) p + xyzw, ``objects``
    {name: (p (3,), quat xyzw (4,))} for every name of OBJECT_NAMES (None: the feature is absent),
    ``images`` {camera: (H, W, 3) uint8} (None: no image features)."""
    frame = {
        "observation.state": np.asarray(state, np.float32),
        "observation.ee_pose": np.asarray(ee_pose, np.float32),
        "action": np.asarray(action, np.float32),
        "task": task,
    }
    if objects is not None:
        frame["observation.object_poses"] = np.concatenate(
            [np.concatenate(objects[n]) for n in OBJECT_NAMES]).astype(np.float32)
    for cam, img in (images or {}).items():
        frame[f"observation.images.{cam}"] = img
    return frame
