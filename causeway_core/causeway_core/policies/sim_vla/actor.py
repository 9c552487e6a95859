"""A trained sim VLA as a closed-loop actor on raw SimWorld observations (eval protocol interface).

``SimVLAActor(path).act(obs, instruction) -> (H, 7)`` numpy chunk in DESIGN.md §6 units. The raw
observation (``sim_bridge.world.SimWorld.observe``) is mapped to the policy inputs exactly as
``sim_bridge.collect`` wrote the training frames: images uint8 (H, W, 3) → float (3, H, W) in [0, 1];
``observation.state`` assembled by the dataset's recorded state names (joint1..6 and drive_joint
from ``joint_positions``, ``gripper`` = measured closure). Object poses are never used.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from causeway_core.policies.sim_vla.loading import load_sim_vla

_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "drive_joint")


def state_from_sim_obs(obs: dict, names: list[str]) -> np.ndarray:
    """``observation.state`` in the dataset's layout (by feature name)."""
    q = np.asarray(obs["joint_positions"], dtype=np.float32)
    out = []
    for n in names:
        if n in _JOINTS:
            out.append(q[_JOINTS.index(n)])
        elif n == "gripper":
            out.append(np.float32(obs["gripper"]))
        else:
            raise ValueError(f"state feature {n!r} has no source in the sim observation")
    return np.asarray(out, dtype=np.float32)


def policy_obs_from_sim(obs: dict, state_names: list[str], camera_keys: list[str]) -> dict:
    if "images" not in obs:
        raise ValueError("sim observation has no images (SimWorld(render=True) is required)")
    out = {"observation.state": state_from_sim_obs(obs, state_names)}
    for key in camera_keys:
        cam = key.rsplit(".", 1)[-1]
        img = np.asarray(obs["images"][cam], dtype=np.uint8)
        out[key] = np.ascontiguousarray(img.transpose(2, 0, 1), dtype=np.float32) / 255.0
    return out


class SimVLAActor:
    """Bare policy actor: decodes one chunk per call (noise from the global RNG for flow/diffusion)."""

    def __init__(self, path: str | Path, device: str = "cpu"):
        path = Path(path)
        meta = json.loads((path / "training.json").read_text())
        self.state_names = list(meta["state_names"])
        self.camera_keys = list(meta["camera_keys"])
        if len(self.state_names) != int(meta.get("state_dim", len(self.state_names))):
            raise ValueError(f"{path}/training.json state names disagree with the state size")
        self.loaded = load_sim_vla(path, device)
        self.chunk_length = self.loaded.policy.config.chunk_size

    def policy_obs(self, obs: dict) -> dict:
        return policy_obs_from_sim(obs, self.state_names, self.camera_keys)

    def act(self, obs: dict, instruction: str) -> np.ndarray:
        with torch.no_grad():
            chunk = self.loaded.chunk(self.policy_obs(obs), instruction)
        return chunk[0].cpu().numpy().astype(float)
