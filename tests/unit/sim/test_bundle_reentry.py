"""causeway bundle --tasks: re-make one task's T* and S_B(g) from new demos, keep the others;
causeway bundle --retarget: re-make T* from the bundle's own M_B, and refuse a task without one."""

import shutil

import numpy as np
import pytest
import yaml

from causeway_core.paths import REPO_ROOT

pytestmark = [pytest.mark.sim, pytest.mark.models]
pytest.importorskip("mujoco")
pytest.importorskip("lerobot.datasets.lerobot_dataset")


@pytest.fixture(scope="module")
def one_corn_demo(tmp_path_factory):
    """Three corn demos: the fewest the T* rule accepts (schedule.yaml target_rule.min_demonstrations)."""
    from sim_bridge.collect import main

    out = tmp_path_factory.mktemp("corn") / "demos"
    assert main(["--tasks", "corn", "--episodes-per-task", "3", "--out", str(out), "--no-render",
                 "--repo-id", "test/corn", "--corn-grasp-yaw", "1.5708"]) == 0
    return out


def _same(a, b) -> bool:
    """Equal, numbers to 1e-12 (a kept T*'s rotation goes through a matrix and back to xyzw)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and set(a) == set(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, float)):
        return np.allclose(a, b, rtol=0, atol=1e-12)
    return a == b


def _sets(folder):
    with np.load(folder / "demonstrated_sets.npz") as z:
        return {k: z[k] for k in z.files}


def test_bundle_tasks_remakes_only_the_named_task(tmp_path, one_corn_demo):
    from causeway_core.bundle import load_bundle, main
    from causeway_core.config import load_basin_config
    from causeway_core.tasks import load_task_library

    bundle = tmp_path / "parallel"
    shutil.copytree(REPO_ROOT / "checkpoints" / "sim" / "parallel", bundle)
    before = yaml.safe_load((bundle / "reentry" / "targets.yaml").read_text())
    sets_before = _sets(bundle / "reentry")
    assert before["corn"]["targets"]["open"]["n_demonstrations"] > 1

    assert main([str(bundle), "--dataset", str(one_corn_demo), "--gain-profile", "parallel", "--tasks", "corn"]) == 0

    after = yaml.safe_load((bundle / "reentry" / "targets.yaml").read_text())
    sets_after = _sets(bundle / "reentry")
    assert set(after) == set(before)
    for task in set(before) - {"corn"}:
        assert _same(after[task], before[task]), task
        for key in (k for k in sets_before if k.startswith(f"{task}/")):
            assert np.array_equal(sets_after[key], sets_before[key]), key
    assert {p: t["n_demonstrations"] for p, t in after["corn"]["targets"].items()} == {"open": 3, "closed": 3}
    assert not _same(after["corn"], before["corn"])
    assert len(sets_after["corn/open/source"]) < len(sets_before["corn/open/source"])
    # the bundle still loads, every task in it, corn's T* the new one
    reentry = load_bundle(bundle, load_task_library(), load_basin_config()).reentry
    assert set(reentry) == set(before) and reentry["corn"].targets.targets["open"].n_demonstrations == 3


def test_bundle_reads_several_datasets_as_one_set_of_demonstrations(tmp_path, one_corn_demo):
    """--dataset A B: the demonstrations of both recording sessions, in order (here the same three
    corn demos twice: six, each T* still one of them); --scene-overrides, which names one
    dataset's episodes, is refused with several."""
    from causeway_core.bundle import main

    bundle = tmp_path / "parallel"
    shutil.copytree(REPO_ROOT / "checkpoints" / "sim" / "parallel", bundle)
    assert main([str(bundle), "--dataset", str(one_corn_demo), str(one_corn_demo), "--gain-profile", "parallel",
                 "--tasks", "corn"]) == 0
    after = yaml.safe_load((bundle / "reentry" / "targets.yaml").read_text())
    assert {p: t["n_demonstrations"] for p, t in after["corn"]["targets"].items()} == {"open": 6, "closed": 6}
    assert all(0 <= t["source"][0] < 6 for t in after["corn"]["targets"].values())
    with pytest.raises(SystemExit):
        main([str(bundle), "--dataset", str(one_corn_demo), str(one_corn_demo), "--gain-profile", "parallel",
              "--scene", "x.yaml", "--scene-overrides", "y.yaml"])


def test_bundle_tasks_refuses_a_task_the_dataset_lacks_and_changes_nothing(tmp_path, one_corn_demo):
    from causeway_core.bundle import main

    bundle = tmp_path / "parallel"
    shutil.copytree(REPO_ROOT / "checkpoints" / "sim" / "parallel", bundle)
    targets = (bundle / "reentry" / "targets.yaml").read_bytes()
    for tasks in ("button", "corn,dance"):
        with pytest.raises(SystemExit):
            main([str(bundle), "--dataset", str(one_corn_demo), "--gain-profile", "parallel", "--tasks", tasks])
    assert (bundle / "reentry" / "targets.yaml").read_bytes() == targets


def test_bundle_retarget_remakes_the_committed_targets_and_refuses_a_bimodal_task(tmp_path, capsys):
    """--retarget on a copy of a committed bundle gives its committed targets.yaml again (T* is a
    function of the shipped M_B); after turning half of corn's demonstrations by a quarter turn
    about the approach axis (two orientation modes the half-turn symmetry does not merge), corn
    is refused by name and nothing is written."""
    from causeway_core.bundle import main
    from causeway_core.geometry import so3_exp

    bundle = tmp_path / "parallel"
    shutil.copytree(REPO_ROOT / "checkpoints" / "sim" / "parallel", bundle)
    committed = yaml.safe_load((bundle / "reentry" / "targets.yaml").read_text())
    assert main([str(bundle), "--retarget"]) == 0
    assert _same(yaml.safe_load((bundle / "reentry" / "targets.yaml").read_text()), committed)
    assert "corn open: T* = corn +" in capsys.readouterr().out

    sets = _sets(bundle / "reentry")
    episodes = sets["corn/open/source"][:, 0]
    turned = np.isin(episodes, np.unique(episodes)[::2])
    quarter = so3_exp([0.0, 0.0, np.pi / 2])
    sets["corn/open/rotation"][turned] = sets["corn/open/rotation"][turned] @ quarter
    np.savez_compressed(bundle / "reentry" / "demonstrated_sets.npz", **sets)
    before = (bundle / "reentry" / "targets.yaml").read_bytes()
    with pytest.raises(SystemExit) as e:
        main([str(bundle), "--retarget"])
    assert e.value.code == 2
    assert "refused: task 'corn' (open phase)" in capsys.readouterr().err
    assert (bundle / "reentry" / "targets.yaml").read_bytes() == before
