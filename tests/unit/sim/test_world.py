"""SimWorld: scene, observation contract, rendering, gripper physics, success predicates."""

import numpy as np
import pytest

pytestmark = pytest.mark.sim
pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def world():
    from sim_bridge.world import SimWorld

    w = SimWorld(render=False)
    yield w
    w.close()


def test_reset_is_reproducible_and_varies_with_index_and_seed(world):
    a = world.reset("plate", 2, 5)["objects"]["bowl"][0]
    b = world.reset("plate", 2, 5)["objects"]["bowl"][0]
    c = world.reset("plate", 2, 6)["objects"]["bowl"][0]
    d = world.reset("plate", 3, 5)["objects"]["bowl"][0]
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert np.linalg.norm(a[:2] - c[:2]) > 1e-4
    assert np.linalg.norm(a[:2] - d[:2]) > 1e-3


def test_observation_contract(world):
    obs = world.reset("corn", 0, 0)
    assert obs["joint_positions"].shape == (7,)
    assert obs["ee_rotation"].shape == (3, 3)
    assert set(obs["objects"]) == {"button", "bowl", "plate", "shelf", "corn", "drawer"}
    for p, q in obs["objects"].values():
        assert p.shape == (3,) and q.shape == (4,) and abs(np.linalg.norm(q) - 1) < 1e-6
    # home pose: TCP at (0.30, 0, 0.30) pointing down (approach axis = world -z)
    np.testing.assert_allclose(obs["ee_position"], [0.30, 0.0, 0.30], atol=0.01)
    assert obs["ee_rotation"][:, 2] @ np.array([0, 0, -1.0]) > 0.99
    # nothing already succeeds at reset
    for task in ("button", "plate", "shelf", "corn"):
        assert not world.success(task)


def test_step_follows_the_ee_delta(world):
    world.reset("button", 0, 0)
    p0, _ = world.ee_pose()
    for _ in range(5):
        world.step([0.01, 0.0, -0.01, 0, 0, 0, 0.0])
    for _ in range(3):
        world.step([0, 0, 0, 0, 0, 0, 0.0])
    p1, _ = world.ee_pose()
    moved = p1 - p0
    assert 0.035 < moved[0] < 0.052 and -0.052 < moved[2] < -0.035 and abs(moved[1]) < 0.005


def test_bad_actions_are_rejected(world):
    world.reset("button", 0, 0)
    with pytest.raises(ValueError, match="7-D"):
        world.step(np.zeros(6))
    with pytest.raises(ValueError, match="non-finite"):
        world.step([0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="unknown task"):
        world.reset("drawer", 0, 0)
    with pytest.raises(ValueError, match="init_index"):
        world.reset("plate", 8, 0)


def test_gripper_closes_and_opens_with_mimic_joints_coupled(world):
    world.reset("button", 0, 0)
    for _ in range(8):
        world.step([0, 0, 0, 0, 0, 0, 1.0])
    assert world.gripper_closure() > 0.95
    q = world.data.qpos
    for adr in world._mimic_qadr:
        assert abs(q[adr] - q[world._grip_qadr]) < 0.02
    for _ in range(8):
        world.step([0, 0, 0, 0, 0, 0, 0.0])
    assert world.gripper_closure() < 0.05


def test_render_both_cameras(world):
    from sim_bridge.world import SimWorld

    w = SimWorld(render=True)
    obs = w.reset("shelf", 0, 0)
    for cam in ("front", "wrist"):
        img = obs["images"][cam]
        assert img.shape == (224, 224, 3) and img.dtype == np.uint8
        assert img.std() > 10  # a scene, not a blank frame
    w.close()
