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


def _first_close_height_mm(ds) -> float:
    """TCP z above the bowl centre (mm) at the first frame whose recorded action closes the gripper."""
    from sim_bridge.collect import EE_POSE_NAMES, OBJECT_POSE_NAMES

    z, bowl_z = EE_POSE_NAMES.index("z"), OBJECT_POSE_NAMES.index("bowl.z")
    for i in range(ds.num_frames):
        item = ds[i]
        if float(item["action"][6]) > 0.5:
            return 1000.0 * float(item["observation.ee_pose"][z] - item["observation.object_poses"][bowl_z])
    raise AssertionError("the expert never closed the gripper")


def test_collect_grasp_aim_and_dart_noise(tmp_path):
    """--grasp-aim-range moves where the expert grasps; --action-noise perturbs what is executed,
    not what is recorded (the labels stay the expert's actions, within its speed cap)."""
    import json

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from sim_bridge.collect import main

    runs = {}
    for name, extra in {"default": [], "high": ["--grasp-aim-range=0.0,0.0"],
                        "noisy": ["--action-noise", "0.002"]}.items():
        out = tmp_path / name
        rc = main(["--tasks", "shelf", "--episodes-per-task", "1", "--out", str(out), "--no-render",
                   "--repo-id", f"test/{name}", *extra])
        assert rc == 0
        runs[name] = (LeRobotDataset(f"test/{name}", root=out), json.loads((out / "collect_summary.json").read_text()))
    default, high = _first_close_height_mm(runs["default"][0]), _first_close_height_mm(runs["high"][0])
    assert default < -4.0          # the expert's own aim is 11 mm below the centre
    assert 0.0 <= high <= 7.0      # it stops within its 5 mm reach tolerance above the aim
    assert runs["high"][1]["grasp_aims_m"]["shelf"] == [0.0]
    assert runs["default"][1]["grasp_aims_m"]["shelf"] == [None]
    noisy, _ = runs["noisy"]
    quiet, _ = runs["default"]
    n = min(noisy.num_frames, quiet.num_frames)
    ee = lambda ds: np.stack([ds[i]["observation.ee_pose"].numpy()[:3] for i in range(n)])  # noqa: E731
    assert np.abs(ee(noisy) - ee(quiet)).max() > 0.002  # the executed motion was perturbed
    labels = np.stack([noisy[i]["action"].numpy() for i in range(noisy.num_frames)])
    assert np.abs(labels[:, :3]).max() <= 0.0111  # the recorded actions are the expert's own


def _tilt_deg(ee_pose: np.ndarray) -> np.ndarray:
    """Angle (deg) between the TCP approach axis and world −z, per frame of observation.ee_pose."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat(ee_pose[:, 3:7]).as_matrix()
    return np.degrees(np.arccos(np.clip(-R[:, 2, 2], -1.0, 1.0)))


def test_collect_rotation_noise_and_start_spread_widen_the_orientations():
    """--rotation-noise and --start-spread make the demos visit tilted hands (the nominal expert
    is top-down within half a degree) while the labels turn the hand back: the recorded
    rotation increments stay within the expert's angular speed cap, and every demo still succeeds."""
    import json
    import tempfile
    from pathlib import Path

    from sim_bridge.collect import main
    from sim_bridge.expert import ExpertConfig

    with tempfile.TemporaryDirectory() as tmp:
        arrays, summaries = {}, {}
        for name, extra in {"nominal": [], "wide": ["--rotation-noise", "0.03", "--start-spread", "0.05,10,30"]}.items():
            out = Path(tmp) / name
            assert main(["--tasks", "plate", "--episodes-per-task", "1", "--out", str(out), "--no-render",
                         "--repo-id", f"test/{name}", "--seed", "7", *extra]) == 0
            arrays[name] = _episode_arrays(out, f"test/{name}")
            summaries[name] = json.loads((out / "collect_summary.json").read_text())
    nominal, wide = _tilt_deg(arrays["nominal"]["observation.ee_pose"]), _tilt_deg(arrays["wide"]["observation.ee_pose"])
    assert nominal.max() < 0.5
    assert np.median(wide) > 0.5 and wide.max() > 2.0
    labels = arrays["wide"]["action"][:, 3:6]
    assert np.linalg.norm(labels, axis=1).max() <= ExpertConfig().w_max + 1e-9
    assert summaries["wide"]["failed"]["plate"] == 0 and summaries["wide"]["rotation_noise_rad"] == 0.03


@pytest.mark.parametrize("bad", [["--grasp-aim-range", "low,high"], ["--grasp-aim-range=0.01,-0.01"],
                                 ["--grasp-aim-range=-0.05,0.0"], ["--action-noise", "0.1"],
                                 ["--action-noise", "-0.001"], ["--rotation-noise", "0.2"],
                                 ["--start-spread", "0.05,10"], ["--start-spread", "0.05,45,0"]])
def test_collect_rejects_bad_augmentation(tmp_path, bad):
    from sim_bridge.collect import main

    with pytest.raises(SystemExit):
        main(["--tasks", "shelf", "--out", str(tmp_path / "x"), "--no-render", *bad])


def _episode_arrays(root, repo_id):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    assert ds.num_episodes == 1
    return {k: np.stack([ds[i][k].numpy() for i in range(ds.num_frames)])
            for k in ("observation.state", "observation.ee_pose", "action")}


@pytest.mark.slow  # three collections at 224 px (40-80 s on 2 cores)
def test_collect_takeover_records_the_expert_from_where_the_policy_led(tmp_path):
    """--takeover: the committed parallel head drives first; the recorded episode is the expert's
    from that state. Led 0 steps it is the plain demo frame for frame; led 60 steps it starts where
    the policy took the hand (over 10 cm from the reset pose) and still ends in success."""
    import json

    from causeway_core.paths import REPO_ROOT
    from sim_bridge.collect import main

    bundle = str(REPO_ROOT / "checkpoints" / "sim" / "parallel")
    common = ["--tasks", "corn", "--episodes-per-task", "1", "--seed", "3", "--images"]
    assert main(common + ["--out", str(tmp_path / "plain"), "--repo-id", "test/plain"]) == 0
    runs = {}
    for lead in (0, 60):
        out = tmp_path / f"led{lead}"
        assert main(common + ["--out", str(out), "--repo-id", f"test/led{lead}", "--takeover", bundle,
                              "--takeover-after", f"{lead},{lead}"]) == 0
        runs[lead] = _episode_arrays(out, f"test/led{lead}")
        summary = json.loads((out / "collect_summary.json").read_text())
        assert summary["takeover"]["led_steps"]["corn"] == [lead] and summary["episodes"]["corn"] == 1
    plain = _episode_arrays(tmp_path / "plain", "test/plain")
    for k in plain:
        np.testing.assert_allclose(runs[0][k], plain[k], atol=1e-6)
    start_gap = np.linalg.norm(runs[60]["observation.ee_pose"][0, :3] - plain["observation.ee_pose"][0, :3])
    assert start_gap > 0.1, start_gap  # the policy moved the hand 60 steps' worth before the expert's first frame
    assert len(runs[60]["action"]) < len(plain["action"])  # the expert finished the policy's approach


@pytest.mark.parametrize("bad", [["--takeover-after", "10,20"],
                                 ["--takeover", "/nonexistent", "--takeover-after", "1,2"],
                                 ["--takeover", ".", "--takeover-after", "20,10"],
                                 ["--takeover", ".", "--takeover-after", "1,2", "--no-render"]])
def test_collect_rejects_a_bad_takeover(tmp_path, bad):
    from sim_bridge.collect import main

    with pytest.raises(SystemExit):
        main(["--tasks", "corn", "--out", str(tmp_path / "x"), *bad])
