"""Fixtures: a tiny synthetic LeRobotDataset with the sim demos' features (built in tmp, offline).

Frames carry random images; the action depends on the instruction (dx = +0.01 for "press the
button", -0.01 for "put the bowl on the plate") and on the state, so a policy can learn it only by
reading the language input.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    """The CI/dev CPUs are shared; torch's default thread pool oversubscribes them badly."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)

TASKS = ("press the button", "put the bowl on the plate")
STATE_NAMES = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "drive_joint", "gripper"]


def build_tiny_dataset(root, episodes_per_task: int = 2, length: int = 20, size: int = 32) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    feats = {
        "observation.images.front": {"dtype": "image", "shape": (size, size, 3), "names": ["height", "width", "channels"]},
        "observation.images.wrist": {"dtype": "image", "shape": (size, size, 3), "names": ["height", "width", "channels"]},
        "observation.state": {"dtype": "float32", "shape": (8,), "names": STATE_NAMES},
        "action": {"dtype": "float32", "shape": (7,), "names": ["dx", "dy", "dz", "drx", "dry", "drz", "g"]},
    }
    ds = LeRobotDataset.create("local/tiny_sim", fps=10, features=feats, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for k, task in enumerate(TASKS):
        for _ in range(episodes_per_task):
            for i in range(length):
                state = rng.normal(size=8).astype(np.float32)
                action = np.zeros(7, np.float32)
                action[0] = 0.01 if k == 0 else -0.01
                action[1] = 0.005 * state[0]
                action[6] = float(i > length // 2)
                ds.add_frame({
                    "observation.images.front": rng.integers(0, 255, (size, size, 3), dtype=np.uint8),
                    "observation.images.wrist": rng.integers(0, 255, (size, size, 3), dtype=np.uint8),
                    "observation.state": state, "action": action, "task": task,
                })
            ds.save_episode()
    ds.finalize()


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_sim") / "ds"
    build_tiny_dataset(root)
    return root


@pytest.fixture(scope="session")
def tiny_checkpoints(tiny_dataset, tmp_path_factory):
    """cpu-small checkpoints of every head trained a few steps on the tiny dataset."""
    from causeway_core.policies.train import main

    out = tmp_path_factory.mktemp("ckpt")
    paths = {}
    for head in ("parallel", "flow", "diffusion"):
        paths[head] = out / head
        rc = main(["--head", head, "--dataset", str(tiny_dataset), "--config", "cpu-small", "--steps", "20",
                   "--log-every", "10", "--output", str(paths[head]), "--device", "cpu", "--seed", "1"])
        assert rc == 0
    return paths
