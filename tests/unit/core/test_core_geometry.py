"""Geometry of the return write (Eq. 5, 12-15): SO(3) maps, pose error signs, decomposition, taper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from causeway_core.geometry import (
    angle_between,
    approach_axis,
    channel_directions,
    matrix_from_quat_xyzw,
    pose_error,
    project_to_so3,
    quat_xyzw_from_matrix,
    roll_gain,
    roll_offset,
    so3_exp,
    so3_log,
    so3_log_batch,
    split_orientation_error,
    unit,
)

finite = st.floats(-1.0, 1.0, allow_nan=False)
axes = st.tuples(finite, finite, finite).map(np.array).filter(lambda v: np.linalg.norm(v) > 1e-3)
# Angles across the whole range, with extra weight near 0 and near π.
angles = st.one_of(
    st.floats(0.0, math.pi),
    st.floats(0.0, 1e-5),
    st.floats(math.pi - 1e-5, math.pi),
    st.floats(math.pi - 1e-2, math.pi),
)


def rotvec(axis, angle):
    return angle * axis / np.linalg.norm(axis)


def is_rotation(R):
    return np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0


@given(axes, angles)
def test_exp_is_a_rotation_and_log_inverts_it(axis, angle):
    w = rotvec(axis, angle)
    R = so3_exp(w)
    assert is_rotation(R)
    w2 = so3_log(R)
    assert np.linalg.norm(w2) <= math.pi + 1e-12
    # exp(log(R)) == R everywhere, including the π double cover.
    np.testing.assert_allclose(so3_exp(w2), R, atol=1e-10)
    if angle < math.pi - 1e-6:
        # Unique logarithm away from π; near π the recovered vector is accurate to ~1e-8.
        np.testing.assert_allclose(w2, w, atol=1e-8)
    else:
        # At (near) π either w or −w is the log.
        assert min(np.linalg.norm(w2 - w), np.linalg.norm(w2 + w)) < 1e-5


def test_log_at_identity_and_exactly_pi():
    np.testing.assert_array_equal(so3_log(np.eye(3)), np.zeros(3))
    for axis in np.eye(3):
        R = 2 * np.outer(axis, axis) - np.eye(3)  # rotation by π about `axis`
        w = so3_log(R)
        np.testing.assert_allclose(np.abs(w), math.pi * axis, atol=1e-12)
        np.testing.assert_allclose(so3_exp(w), R, atol=1e-12)


def test_exp_near_zero_is_smooth():
    w = np.array([1e-9, -2e-9, 3e-9])
    R = so3_exp(w)
    np.testing.assert_allclose(R, np.eye(3) + np.array([[0, -3e-9, -2e-9], [3e-9, 0, -1e-9], [2e-9, 1e-9, 0]]), atol=1e-17)
    np.testing.assert_allclose(so3_log(R), w, rtol=1e-6, atol=1e-20)


@given(st.lists(st.tuples(axes, angles), min_size=1, max_size=8))
def test_batched_log_matches_scalar(pairs):
    Rs = np.stack([so3_exp(rotvec(a, t)) for a, t in pairs])
    batch = so3_log_batch(Rs)
    for R, w in zip(Rs, batch):
        np.testing.assert_allclose(so3_exp(w), R, atol=1e-10)
        np.testing.assert_allclose(w, so3_log(R), atol=1e-10)


@given(axes, angles, axes, angles, st.tuples(finite, finite, finite), st.tuples(finite, finite, finite))
def test_pose_error_sign_left_increment_reaches_target(a1, t1, a2, t2, p_star, p):
    """e_r = log(R* Rᵀ)^∨: applying Exp(e_r) on the LEFT of R gives R*; e_p = p* − p."""
    R_star = so3_exp(rotvec(a1, t1))
    R = so3_exp(rotvec(a2, t2))
    e_p, e_r = pose_error(p_star, R_star, p, R)
    np.testing.assert_allclose(so3_exp(e_r) @ R, R_star, atol=1e-9)
    np.testing.assert_allclose(np.asarray(p) + e_p, p_star, atol=1e-15)


def test_pose_error_known_case():
    # Target: 0.3 rad about world z from identity; current: identity. e_r = +0.3 ẑ.
    e_p, e_r = pose_error([0.1, 0, 0], so3_exp([0, 0, 0.3]), [0, 0, 0], np.eye(3))
    np.testing.assert_allclose(e_p, [0.1, 0, 0])
    np.testing.assert_allclose(e_r, [0, 0, 0.3], atol=1e-15)


@given(st.tuples(finite, finite, finite).map(np.array), axes)
def test_split_orientation_error(e_r, z):
    z_w = z / np.linalg.norm(z)
    e_perp, r = split_orientation_error(e_r, z_w)
    assert abs(e_perp @ z_w) < 1e-12
    np.testing.assert_allclose(e_perp + r * z_w, e_r, atol=1e-12)
    assert r == pytest.approx(e_r @ z_w, abs=1e-15)


def test_approach_axis_is_third_column():
    R = so3_exp([0.2, -0.4, 1.1])
    np.testing.assert_allclose(approach_axis(R), R[:, 2])


@given(st.floats(-4, 4), st.floats(0.0, 5.0), st.floats(0.01, 2.0), st.floats(0.0, 0.5))
def test_roll_taper_shape(r, alpha_max, kappa, eps):
    a = roll_gain(r, alpha_max, kappa, eps)
    assert 0.0 <= a <= alpha_max
    assert roll_gain(-r, alpha_max, kappa, eps) == a  # even in r
    if abs(r) <= eps:
        assert a == 0.0  # dead band
    elif abs(r) >= kappa:
        assert a == pytest.approx(alpha_max)  # saturated
    else:
        assert a == pytest.approx(alpha_max * abs(r) / kappa)  # proportional band


def test_roll_taper_monotone_and_dead_band_edge():
    rs = np.linspace(0, 1, 201)
    g = [roll_gain(r, 2.0, 0.3, 0.05) for r in rs]
    assert all(b >= a for a, b in zip(g, g[1:]))
    assert roll_gain(0.05, 2.0, 0.3, 0.05) == 0.0
    assert roll_gain(0.0500001, 2.0, 0.3, 0.05) > 0.0
    assert roll_gain(0.3, 2.0, 0.3, 0.05) == pytest.approx(2.0)


@pytest.mark.parametrize(
    "kwargs, msg",
    [({"kappa": 0.0}, "kappa"), ({"eps": -0.1}, "eps"), ({"alpha_max": -1.0}, "alpha_max"), ({"r": math.nan}, "r")],
)
def test_roll_gain_rejects_bad_parameters(kwargs, msg):
    args = {"r": 0.2, "alpha_max": 1.0, "kappa": 0.3, "eps": 0.01, **kwargs}
    with pytest.raises(ValueError, match=msg):
        roll_gain(**args)


def test_unit_zero_and_nonzero():
    np.testing.assert_array_equal(unit([0, 0, 0]), np.zeros(3))
    np.testing.assert_array_equal(unit([1e-12, 0, 0]), np.zeros(3))
    np.testing.assert_allclose(unit([3, 0, 4]), [0.6, 0, 0.8])


def test_channel_directions_defined_at_zero_error():
    R = so3_exp([0.1, 0.2, 0.3])
    d = channel_directions([0.1, 0.2, 0.3], R, [0.1, 0.2, 0.3], R)
    for v in (d.u_p, d.u_perp, d.u_roll, d.e_p, d.e_perp):
        np.testing.assert_array_equal(v, np.zeros(3))
    assert d.r == 0.0


def test_channel_directions_signs():
    # Current: identity (ẑ_w = world z). Target rolled by −0.4 about z and tilted about x.
    R_star = so3_exp([0.5, 0, 0]) @ so3_exp([0, 0, -0.4])
    d = channel_directions([0, 0, 0.2], R_star, [0, 0, 0], np.eye(3))
    np.testing.assert_allclose(d.u_p, [0, 0, 1])
    np.testing.assert_allclose(d.z_w, [0, 0, 1])
    assert d.r < 0
    np.testing.assert_allclose(d.u_roll, [0, 0, -1])  # sign(r) ẑ_w
    assert d.u_perp @ np.array([1.0, 0, 0]) > 0.9  # tilt about +x
    assert abs(np.linalg.norm(d.u_perp) - 1) < 1e-12


@given(axes, st.floats(-1.0, 1.0), axes, angles)
def test_roll_offset_of_pure_roll_perturbation(ax, rho, base_ax, base_t):
    R_ref = so3_exp(rotvec(base_ax, base_t))
    z = R_ref[:, 2]
    R = so3_exp(rho * z) @ R_ref  # roll by ρ about the approach axis
    assert roll_offset(R_ref, R) == pytest.approx(rho, abs=1e-9)


@given(axes, angles)
def test_quaternion_round_trip(axis, angle):
    R = so3_exp(rotvec(axis, angle))
    q = quat_xyzw_from_matrix(R)
    assert q[3] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(matrix_from_quat_xyzw(q), R, atol=1e-10)


def test_quaternion_convention_xyzw():
    q = quat_xyzw_from_matrix(so3_exp([0, 0, math.pi / 2]))
    np.testing.assert_allclose(q, [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)], atol=1e-12)


def test_project_to_so3_and_angle_between():
    R = so3_exp([0.3, -0.2, 0.9])
    np.testing.assert_allclose(project_to_so3(R + 1e-3 * np.ones((3, 3))), R, atol=5e-3)
    assert is_rotation(project_to_so3(np.random.default_rng(0).normal(size=(3, 3))))
    assert angle_between([1, 0, 0], [0, 1, 0]) == pytest.approx(math.pi / 2)
    assert angle_between([1, 0, 0], [-1, 1e-9, 0]) == pytest.approx(math.pi)


@pytest.mark.parametrize(
    "call, msg",
    [
        (lambda: so3_exp([1, 2]), "3-vector"),
        (lambda: so3_exp([math.nan, 0, 0]), "finite"),
        (lambda: so3_log(np.ones((3, 3))), "not a rotation"),
        (lambda: so3_log(np.diag([1.0, 1.0, -1.0])), "not a rotation"),
        (lambda: pose_error([0, 0, 0], np.eye(2), [0, 0, 0], np.eye(3)), "R_star"),
        (lambda: split_orientation_error([1, 0, 0], [0, 0, 0]), "z_w"),
    ],
)
def test_bad_input_is_rejected_with_a_clear_message(call, msg):
    with pytest.raises(ValueError, match=msg):
        call()
