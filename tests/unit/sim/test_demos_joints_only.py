"""Demonstrations and bundles from a dataset with joints and actions only (as recorded on the real
xArm): the EE pose is FK of the joints, the object poses come from a scene file (+ per-episode
overrides).

The sim dataset of ``causeway collect`` is stripped of ``observation.ee_pose`` and
``observation.object_poses`` (parquet, meta/info.json, stats). Two references:

* MuJoCo's own kinematics at each recorded (float32) joint vector, and the dataset a perfect
  sensor of a static scene would record (that TCP; each episode's object poses of its first frame,
  held): FK matches within 1e-6 m and the T* made from the joints-only dataset + scene file equals
  that dataset's T*;
* the dataset as collected: its ``observation.ee_pose`` is MuJoCo's site position read after
  ``mj_step``, i.e. of the joints one 2 ms physics step earlier (up to 0.24 mm off the recorded
  joints' TCP while moving), and its object poses move (the pressed button, the carried bowl). T*
  is made from the same demonstration step with the same gripper state and reference, within
  0.5 mm.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.sim, pytest.mark.models]
pytest.importorskip("mujoco")
pytest.importorskip("lerobot.datasets.lerobot_dataset")

DROP = ("observation.ee_pose", "observation.object_poses")


def strip_to_joints(src: Path, dst: Path) -> Path:
    """A copy of the LeRobotDataset at ``src`` without the EE and object pose features."""
    import pyarrow.parquet as pq

    shutil.copytree(src, dst)
    for f in (dst / "data").glob("chunk-*/*.parquet"):
        t = pq.read_table(f)
        pq.write_table(t.drop_columns([c for c in DROP if c in t.column_names]), f)
    for f in (dst / "meta" / "episodes").glob("chunk-*/*.parquet"):
        t = pq.read_table(f)
        pq.write_table(t.drop_columns([c for c in t.column_names if any(c.startswith(f"stats/{d}/") for d in DROP)]), f)
    for name in ("info.json", "stats.json"):
        path = dst / "meta" / name
        data = json.loads(path.read_text())
        table = data["features"] if name == "info.json" else data
        for d in DROP:
            table.pop(d, None)
        path.write_text(json.dumps(data, indent=4))
    return dst


def _frames(root: Path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pa.concat_tables([pq.read_table(f) for f in sorted((root / "data").glob("chunk-*/*.parquet"))]).to_pandas()


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    from sim_bridge.collect import OBJECT_POSE_NAMES, main

    root = tmp_path_factory.mktemp("joints_only")
    full = root / "full"
    assert main(["--tasks", "button,plate", "--episodes-per-task", "3", "--out", str(full), "--no-render",
                 "--repo-id", "test/full"]) == 0
    stripped = strip_to_joints(full, root / "stripped")
    # Each episode's object poses of its first frame: episode 0's as the scene file, all as overrides.
    frames = _frames(full)
    objects = [n[:-2] for n in OBJECT_POSE_NAMES if n.endswith(".x")]
    first = {int(ep): np.asarray(g.sort_values("frame_index")["observation.object_poses"].iloc[0], float)
             for ep, g in frames.groupby("episode_index")}

    def entries(v):
        return {o: {"position": [float(x) for x in v[7 * i:7 * i + 3]],
                    "orientation": [float(x) for x in v[7 * i + 3:7 * i + 7] / np.linalg.norm(v[7 * i + 3:7 * i + 7])]}
                for i, o in enumerate(objects)}

    scene = root / "scene.yaml"
    scene.write_text(yaml.safe_dump({"frame_id": "link_base", "objects": entries(first[0])}, sort_keys=False))
    overrides = root / "overrides.yaml"
    overrides.write_text(yaml.safe_dump({"episodes": {ep: entries(v) for ep, v in first.items() if ep != 0}}))
    return {"full": full, "stripped": stripped, "scene": scene, "overrides": overrides, "root": root,
            "first": first, "objects": objects}


def _mujoco_tcp(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's TCP site pose (kinematics only) at each joint row (T, 6)."""
    import mujoco

    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    try:
        ps, Rs = [], []
        for q in joints:
            world.data.qpos[world._arm_qadr] = q
            mujoco.mj_kinematics(world.model, world.data)
            ps.append(world.data.site_xpos[world._tcp_site].copy())
            Rs.append(world.data.site_xmat[world._tcp_site].reshape(3, 3).copy())
        return np.stack(ps), np.stack(Rs)
    finally:
        world.close()


def _perfect_sensor_dataset(datasets) -> Path:
    """The full dataset with ee_pose = MuJoCo's TCP at the recorded joints and object poses held at
    each episode's first frame (what a static scene records)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from scipy.spatial.transform import Rotation

    dst = datasets["root"] / "perfect"
    if dst.exists():
        return dst
    shutil.copytree(datasets["full"], dst)
    for f in (dst / "data").glob("chunk-*/*.parquet"):
        t = pq.read_table(f)
        df = t.to_pandas()
        joints = np.stack(df["observation.state"].to_numpy()).astype(float)[:, :6]
        p, R = _mujoco_tcp(joints)
        ee = np.concatenate([p, Rotation.from_matrix(R).as_quat()], axis=1).astype(np.float32)  # xyzw
        objs = np.stack([datasets["first"][int(e)] for e in df["episode_index"]]).astype(np.float32)
        cols = {"observation.ee_pose": ee, "observation.object_poses": objs}
        for name, arr in cols.items():
            i = t.column_names.index(name)
            t = t.set_column(i, name, pa.array(list(arr), type=t.schema.field(name).type))
        pq.write_table(t, f)
    return dst


def test_the_stripped_dataset_is_a_lerobot_dataset_with_joints_and_actions_only(datasets):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("test/stripped", root=datasets["stripped"])
    assert ds.num_episodes == 6
    item = ds[0]
    assert not set(DROP) & set(item) and item["observation.state"].shape == (8,)


def test_a_joints_only_dataset_needs_a_scene_file(datasets):
    from causeway_core.demos import load_demonstrations
    from causeway_core.tasks import load_task_library

    with pytest.raises(ValueError, match="no observation.object_poses.*--scene"):
        load_demonstrations(datasets["stripped"], load_task_library())
    with pytest.raises(ValueError, match="records observation.object_poses"):
        load_demonstrations(datasets["full"], load_task_library(), scene=datasets["scene"])


def test_fk_of_the_joints_is_the_tcp_of_the_recorded_joints(datasets):
    from causeway_core.demos import load_demonstrations
    from causeway_core.tasks import load_task_library

    library = load_task_library()
    joints_only = load_demonstrations(datasets["stripped"], library, scene=datasets["scene"],
                                      overrides=datasets["overrides"])
    recorded = load_demonstrations(datasets["full"], library)
    frames = _frames(datasets["full"]).sort_values(["episode_index", "frame_index"])
    assert [d.task for d in joints_only] == [d.task for d in recorded] == ["button"] * 3 + ["plate"] * 3
    worst_p = worst_R = worst_recorded = 0.0
    for ep, (a, b) in enumerate(zip(joints_only, recorded)):
        joints = np.stack(frames[frames["episode_index"] == ep]["observation.state"].to_numpy()).astype(float)[:, :6]
        p, R = _mujoco_tcp(joints)
        worst_p = max(worst_p, float(np.abs(a.ee_pos - p).max()))
        worst_R = max(worst_R, float(np.abs(a.ee_rot - R).max()))
        worst_recorded = max(worst_recorded, float(np.linalg.norm(a.ee_pos - b.ee_pos, axis=1).max()))
        np.testing.assert_array_equal(a.gripper, b.gripper)
        np.testing.assert_array_equal(a.gripper_cmd, b.gripper_cmd)
        for name in datasets["objects"]:  # held at the episode's first-frame pose (overrides for ep > 0)
            np.testing.assert_allclose(a.object_pos[name], np.tile(b.object_pos[name][0], (a.length, 1)), atol=1e-6)
    assert worst_p < 1e-6, worst_p  # m
    assert worst_R < 5e-6, worst_R  # rotation-matrix entries (~rad): the two models agree to ~1e-6
    # The collected ee_pose is one physics step behind the joints (module docstring): close, not equal.
    assert 1e-6 < worst_recorded < 3e-4, worst_recorded


def _assert_same_target(a: dict, b: dict, atol: float) -> None:
    """Every field of two ReentryTarget dicts equal; the numbers within ``atol``."""
    assert set(a) == set(b)
    for k in a:
        if isinstance(a[k], float) or (isinstance(a[k], list) and k != "source"):
            np.testing.assert_allclose(a[k], b[k], atol=atol, err_msg=k)
        else:
            assert a[k] == b[k], (k, a[k], b[k])


def _targets(reentry) -> dict:
    return {(task, ph): t.to_dict() for task in reentry for ph, t in reentry[task].targets.targets.items()}


def test_t_star_from_joints_and_the_scene_file_equals_the_recorded_datasets(datasets):
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.demos import load_demonstrations
    from causeway_core.reentry import ReentryLibrary
    from causeway_core.tasks import load_task_library

    library, basin, schedule = load_task_library(), load_basin_config(), load_schedule_config()

    def t_star(root, **kw):
        return _targets(ReentryLibrary.from_demonstrations(load_demonstrations(root, library, **kw), library,
                                                           basin, schedule))

    joints_only = t_star(datasets["stripped"], scene=datasets["scene"], overrides=datasets["overrides"])
    perfect = t_star(_perfect_sensor_dataset(datasets))
    collected = t_star(datasets["full"])
    assert set(joints_only) == set(perfect) == set(collected) == {("button", "open"), ("plate", "open"),
                                                                   ("plate", "closed")}
    for key, t in joints_only.items():
        _assert_same_target(t, perfect[key], atol=1e-6)
        c = collected[key]
        for field in ("reference", "gripper_label", "source", "support", "n_demonstrations", "rule"):
            assert t[field] == c[field], (key, field, t[field], c[field])
        np.testing.assert_allclose(t["offset_m"], c["offset_m"], atol=5e-4)
        np.testing.assert_allclose(np.abs(np.dot(t["rotation_xyzw"], c["rotation_xyzw"])), 1.0, atol=1e-6)


def test_causeway_bundle_with_a_scene_file(datasets, tmp_path):
    from causeway_core.bundle import main
    from causeway_core.config import load_basin_config
    from causeway_core.paths import REPO_ROOT
    from causeway_core.reentry import ReentryLibrary
    from causeway_core.tasks import load_task_library

    library, basin = load_task_library(), load_basin_config()

    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    shutil.copy(REPO_ROOT / "checkpoints" / "sim" / "flow" / "config.json", ckpt / "config.json")
    with pytest.raises(SystemExit):  # a joints-only dataset without its scene file
        main([str(ckpt), "--dataset", str(datasets["stripped"]), "--gain-profile", "flow"])
    with pytest.raises(SystemExit):
        main([str(ckpt), "--retarget", "--scene", str(datasets["scene"])])
    assert main([str(ckpt), "--dataset", str(datasets["stripped"]), "--gain-profile", "flow",
                 "--scene", str(datasets["scene"]), "--scene-overrides", str(datasets["overrides"])]) == 0
    written = yaml.safe_load((ckpt / "reentry" / "targets.yaml").read_text())
    assert written, "no targets written"
    perfect = tmp_path / "perfect_ckpt"
    perfect.mkdir()
    shutil.copy(ckpt / "config.json", perfect / "config.json")
    assert main([str(perfect), "--dataset", str(_perfect_sensor_dataset(datasets)), "--gain-profile", "flow"]) == 0
    a, b = (_targets(ReentryLibrary.load(c / "reentry", library, basin)) for c in (ckpt, perfect))
    assert set(a) == set(b) == {("button", "open"), ("plate", "open"), ("plate", "closed")}
    for key in a:
        _assert_same_target(a[key], b[key], atol=1e-6)
