"""One robot observation, and its policy-input layout (shared by the ROS node, the sim and demos).

The same layout is written into the demonstration datasets (``sim_bridge.collect``) and fed to
every policy at run time, so a policy trained on the sim demos sees on the robot exactly what it
saw in training:

* ``observation.images.front`` / ``observation.images.wrist``: float32 (3, H, W) in [0, 1] (RGB);
* ``observation.state``: float32 (8,) = [joint1 … joint6 (rad), drive_joint (rad, 0 open … 0.85
  closed), gripper closure (0 open … 1 closed)] — the layout ``sim_bridge.collect`` records.

Object poses are NOT a policy input (a VLA sees images, instruction and proprioception); they feed
the object-centric state ξ (Eq. 2) of the core only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

CAMERAS = ("front", "wrist")
STATE_KEY = "observation.state"
STATE_DIM = 8
DRIVE_JOINT_CLOSED = 0.85  # rad at closure 1.0


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


@dataclass(frozen=True)
class RobotObservation:
    """A synchronised snapshot of the robot (world frame ``link_base``, SI units).

    joint_positions (6,) rad; gripper_closure measured closure in [0, 1] (drive_joint / 0.85);
    images {camera: uint8 (H, W, 3) RGB}; object_positions {name: (3,) m};
    stamp seconds (ROS time or sim time) of the joint state.
    """

    joint_positions: np.ndarray
    gripper_closure: float
    images: Mapping[str, np.ndarray]
    object_positions: Mapping[str, np.ndarray] = field(default_factory=dict)
    stamp: float = 0.0

    def __post_init__(self) -> None:
        q = np.asarray(self.joint_positions, dtype=float).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint_positions must be 6 finite values (rad), got {self.joint_positions!r}")
        c = float(self.gripper_closure)
        if not math.isfinite(c) or not -0.05 <= c <= 1.05:
            raise ValueError(f"gripper_closure must be in [0, 1], got {self.gripper_closure!r}")
        for cam, img in self.images.items():
            a = np.asarray(img)
            if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8 or a.shape[0] < 8 or a.shape[1] < 8:
                raise ValueError(f"image {cam!r} must be uint8 (H, W, 3), got {a.dtype} {a.shape}")
        objs = {}
        for name, pos in self.object_positions.items():
            p = np.asarray(pos, dtype=float).reshape(-1)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"object {name!r} position must be 3 finite values, got {pos!r}")
            objs[str(name)] = p
        object.__setattr__(self, "joint_positions", q)
        object.__setattr__(self, "gripper_closure", min(1.0, max(0.0, c)))
        object.__setattr__(self, "object_positions", objs)


def policy_state(joint_positions, gripper_closure: float) -> np.ndarray:
    """``observation.state`` (8,) float32: joints (rad), drive_joint (rad), closure."""
    c = np.float32(gripper_closure)
    return np.concatenate([np.asarray(joint_positions, dtype=np.float32).reshape(6), [c * DRIVE_JOINT_CLOSED, c]])


def policy_image(image: np.ndarray) -> np.ndarray:
    """uint8 (H, W, 3) → float32 (3, H, W) in [0, 1]."""
    return np.ascontiguousarray(np.asarray(image, dtype=np.uint8).transpose(2, 0, 1), dtype=np.float32) / 255.0


def policy_inputs(obs: RobotObservation, cameras: tuple[str, ...] = CAMERAS) -> dict[str, np.ndarray]:
    """The policy-input dict of ``obs`` (see the module docstring); missing cameras are an error."""
    missing = [c for c in cameras if c not in obs.images]
    if missing:
        raise ValueError(f"observation lacks camera images {missing} (has {sorted(obs.images)})")
    out = {image_key(c): policy_image(obs.images[c]) for c in cameras}
    out[STATE_KEY] = policy_state(obs.joint_positions, obs.gripper_closure)
    return out
