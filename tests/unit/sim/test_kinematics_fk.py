"""FK agreement MuJoCo (scene built from the URDF) vs Pinocchio (same URDF), and IK round trips."""

import numpy as np
import pytest

pytestmark = pytest.mark.sim

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def kin():
    from causeway_core.kinematics import XArm6Kinematics

    return XArm6Kinematics()


@pytest.fixture(scope="module")
def model():
    from sim_bridge.scene import build_model

    return build_model()


def test_fk_mujoco_matches_pinocchio_at_random_configurations(kin, model):
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"joint{i}")] for i in range(1, 7)]
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    rng = np.random.default_rng(0)
    worst_p = worst_r = 0.0
    for _ in range(100):
        q = rng.uniform(kin.lower, kin.upper)
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        p, R = kin.fk(q)
        worst_p = max(worst_p, np.abs(data.site_xpos[site] - p).max())
        worst_r = max(worst_r, np.abs(data.site_xmat[site].reshape(3, 3) - R).max())
    print(f"FK max error MuJoCo vs Pinocchio: position {worst_p:.2e} m, rotation matrix {worst_r:.2e}")
    # the cached MJCF stores numbers as text (~7 significant digits), hence not machine precision
    assert worst_p < 1e-5 and worst_r < 1e-5, (worst_p, worst_r)


def test_jacobian_matches_finite_differences(kin):
    q = np.array([0.3, -0.5, -0.9, 0.2, 1.2, -0.4])
    J = kin.jacobian(q)
    eps = 1e-6
    p0, R0 = kin.fk(q)
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = eps
        p1, R1 = kin.fk(q + dq)
        np.testing.assert_allclose((p1 - p0) / eps, J[:3, i], atol=1e-4)
        W = R1 @ R0.T
        w = np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2 / eps
        np.testing.assert_allclose(w, J[3:, i], atol=1e-4)


def test_ik_reaches_fk_of_random_reachable_poses(kin):
    rng = np.random.default_rng(1)
    home = np.array([0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0])
    for _ in range(10):
        q_goal = home + rng.uniform(-0.3, 0.3, 6)
        p, R = kin.fk(q_goal)
        res = kin.ik(p, R, home)
        assert res.converged, res
        p2, R2 = kin.fk(res.q)
        assert np.linalg.norm(p2 - p) < 2e-4


def test_apply_ee_delta_moves_tcp_by_the_delta_left_multiplied(kin):
    from causeway_core.geometry import so3_exp

    q = np.array([0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0])
    p, R = kin.fk(q)
    dp, dr = np.array([0.01, -0.02, 0.005]), np.array([0.0, 0.05, 0.1])
    res = kin.apply_ee_delta(q, dp, dr)
    p2, R2 = kin.fk(res.q)
    np.testing.assert_allclose(p2, p + dp, atol=2e-4)
    np.testing.assert_allclose(R2, so3_exp(dr) @ R, atol=2e-3)


def test_bad_joint_vector_is_rejected(kin):
    with pytest.raises(ValueError, match="6 arm joint"):
        kin.fk(np.zeros(5))
