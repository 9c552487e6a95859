"""causeway collect -> LeRobotDataset v3 on disk, read back with LeRobotDataset."""

import numpy as np
import pytest

pytestmark = [pytest.mark.sim, pytest.mark.models]
pytest.importorskip("mujoco")
pytest.importorskip("lerobot.datasets.lerobot_dataset")


def test_collect_two_episodes_and_read_back(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from sim_bridge.collect import main

    out = tmp_path / "demos"
    rc = main(["--tasks", "button,shelf", "--episodes-per-task", "1", "--out", str(out),
               "--no-render", "--repo-id", "test/sim"])
    assert rc == 0
    ds = LeRobotDataset("test/sim", root=out)
    assert ds.num_episodes == 2
    tasks = set(ds.meta.tasks.index)
    assert tasks == {"press the button", "put the bowl on the shelf"}
    item = ds[ds.num_frames - 1]
    assert item["action"].shape == (7,)
    assert item["observation.state"].shape == (8,)
    assert item["observation.object_poses"].shape == (42,)
    assert item["task"] == "put the bowl on the shelf"
    # the gripper closure entry of the state is in [0, 1] and the final shelf frame is released
    assert 0.0 <= float(item["observation.state"][7]) <= 1.0
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    assert np.abs(actions[:, :3]).max() <= 0.0111  # expert's speed cap per step


def test_collect_rejects_unknown_task(tmp_path):
    from sim_bridge.collect import main

    with pytest.raises(SystemExit):
        main(["--tasks", "dance", "--out", str(tmp_path / "x"), "--no-render"])
