"""The T* rule on synthetic demonstrations with a known answer; T0 (Eq. 17); neighbourhood;
serialisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core_synth import CONTACT_OFFSET, R_DOWN, STEP, button_demo, pick_place_demo

from causeway_core.config import BasinConfig, Neighbourhood, TargetRuleConfig
from causeway_core.geometry import so3_exp, so3_log
from causeway_core.state import CLOSED_PHASE, OPEN_PHASE
from causeway_core.targets import (
    ReentryTarget,
    TaskTargets,
    extract_target,
    extract_task_targets,
    in_neighbourhood,
    mean_rotation,
    prepoint,
)
from causeway_core.tasks import load_task_library

LIB = load_task_library()
CFG = BasinConfig()
RULE = TargetRuleConfig()


def rot_close(A, B, atol=1e-9):
    return np.linalg.norm(so3_log(A @ B.T)) < atol


def test_open_phase_target_known_answer_over_varied_demos():
    """Demos with different bowl positions and approach directions: p* − p_bowl is the mean of
    contact_offset + 0.12·u_i, and R* the common orientation."""
    dirs = [(0, 0, 1), (0.3, 0, 1), (-0.3, 0.2, 1), (0, -0.4, 1)]
    bowls = [(0.45, 0.0, 0.05), (0.5, 0.1, 0.05), (0.4, -0.1, 0.05), (0.42, 0.05, 0.06)]
    demos, expected = [], []
    for d, b in zip(dirs, bowls):
        demo, info = pick_place_demo(obj_pos=b, approach_dir=d)
        demos.append(demo)
        expected.append(CONTACT_OFFSET + RULE.approach_offset_m * info["u"])
    t = extract_target(demos, LIB["plate"], OPEN_PHASE, CFG, RULE)
    assert t.reference == "bowl" and t.n_demonstrations == 4 and t.n_short == 0
    np.testing.assert_allclose(t.offset, np.mean(expected, axis=0), atol=1e-12)
    assert rot_close(t.rotation, R_DOWN)
    assert t.position_spread_m > 0.0 and t.rotation_spread_rad < 1e-9
    # It follows the object.
    p_star, R_star = t.world_pose({"bowl": np.array([0.1, 0.2, 0.3])})
    np.testing.assert_allclose(p_star, [0.1, 0.2, 0.3] + t.offset)


def test_open_phase_target_interpolates_between_steps():
    """Rotation changing at a constant rate along the approach: T* sits at the fractional step
    where the hand is 0.12 m from contact, and R* is the rotation at that fractional step."""
    rate = np.array([0.0, 0.01, 0.02])
    # 0.1234 m falls between two demonstration steps (0.01 m apart).
    demo, info = pick_place_demo(rot_rate=rate, n_approach=30)
    rule = TargetRuleConfig(approach_offset_m=0.1234, placement_offset_m=0.05)
    t = extract_target([demo], LIB["plate"], OPEN_PHASE, CFG, rule)
    np.testing.assert_allclose(t.offset, CONTACT_OFFSET + 0.1234 * info["u"], atol=1e-12)
    k = info["t_contact"] - 0.1234 / STEP  # fractional step index
    assert rot_close(t.rotation, so3_exp(rate * k) @ R_DOWN, atol=1e-9)


def test_closed_phase_target_known_answer():
    demos, expected = [], []
    for b, q in (((0.45, 0.0, 0.05), (0.45, 0.3, 0.02)), ((0.5, 0.1, 0.05), (0.4, 0.35, 0.02))):
        demo, info = pick_place_demo(obj_pos=b, dest_pos=q)
        demos.append(demo)
        expected.append(info["contact"] + np.array([0, 0, RULE.placement_offset_m]) - np.asarray(q))
    t = extract_target(demos, LIB["plate"], CLOSED_PHASE, CFG, RULE)
    assert t.reference == "plate"
    np.testing.assert_allclose(t.offset, np.mean(expected, axis=0), atol=1e-12)
    assert rot_close(t.rotation, R_DOWN)


def test_short_demo_uses_its_start_and_says_so():
    demo, info = pick_place_demo(n_approach=5)  # only 0.05 m of approach
    t = extract_target([demo], LIB["plate"], OPEN_PHASE, CFG, RULE)
    assert t.n_short == 1
    np.testing.assert_allclose(t.offset, CONTACT_OFFSET + 5 * STEP * info["u"], atol=1e-12)


def test_button_has_only_an_open_target():
    demo, info = button_demo()
    tt = extract_task_targets([demo], LIB["button"], CFG, RULE)
    assert set(tt.targets) == {OPEN_PHASE}
    np.testing.assert_allclose(tt[OPEN_PHASE].offset, CONTACT_OFFSET + 0.12 * info["u"], atol=1e-12)
    with pytest.raises(ValueError, match="no grasp"):
        extract_target([demo], LIB["button"], CLOSED_PHASE, CFG, RULE)


def test_mean_rotation_known_answers():
    base = so3_exp([0.3, -0.5, 0.2])
    axis = np.array([0.0, 0.6, 0.8])
    Rs = [so3_exp(a * axis) @ base for a in (-0.4, -0.1, 0.1, 0.4)]
    assert rot_close(mean_rotation(Rs), base, atol=1e-10)
    assert rot_close(mean_rotation([base]), base, atol=1e-12)
    # Karcher mean of two rotations is the geodesic midpoint.
    R1, R2 = so3_exp([0.0, 0.0, 0.2]) @ base, so3_exp([0.0, 0.0, 1.4]) @ base
    assert rot_close(mean_rotation([R1, R2]), so3_exp([0.0, 0.0, 0.8]) @ base, atol=1e-9)


def test_prepoint_eq17():
    p_star = np.array([0.4, 0.0, 0.2])
    p0 = prepoint(p_star, R_DOWN, 0.05)  # ẑ*_w = −z: the pre-point is 5 cm above
    np.testing.assert_allclose(p0, [0.4, 0.0, 0.25], atol=1e-15)
    R = so3_exp([0, math.pi / 2, 0])  # ẑ*_w = +x
    np.testing.assert_allclose(prepoint(p_star, R, 0.1), [0.3, 0.0, 0.2], atol=1e-15)
    with pytest.raises(ValueError, match="d0"):
        prepoint(p_star, R, -0.1)


def test_neighbourhood():
    nb = Neighbourhood(position_m=0.03, approach_axis_deg=20.0)
    p_star = np.array([0.4, 0.0, 0.2])
    assert in_neighbourhood(p_star + [0.0299, 0, 0], R_DOWN, p_star, R_DOWN, nb)
    assert not in_neighbourhood(p_star + [0.0301, 0, 0], R_DOWN, p_star, R_DOWN, nb)
    tilt = lambda deg: so3_exp([math.radians(deg), 0, 0]) @ R_DOWN  # noqa: E731
    assert in_neighbourhood(p_star, tilt(19.9), p_star, R_DOWN, nb)
    assert not in_neighbourhood(p_star, tilt(20.1), p_star, R_DOWN, nb)
    # Roll is not part of the neighbourhood.
    assert in_neighbourhood(p_star, so3_exp(2.0 * R_DOWN[:, 2]) @ R_DOWN, p_star, R_DOWN, nb)


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_targets_round_trip_through_files(tmp_path, suffix):
    demo, _ = pick_place_demo(rot_rate=(0.01, 0.0, 0.03))
    tt = extract_task_targets([demo], LIB["plate"], CFG, RULE)
    path = tmp_path / f"plate_targets{suffix}"
    tt.save(path)
    back = TaskTargets.load(path)
    assert set(back.targets) == {OPEN_PHASE, CLOSED_PHASE}
    for ph in back.targets:
        a, b = tt[ph], back[ph]
        np.testing.assert_allclose(b.offset, a.offset, atol=1e-15)
        assert rot_close(b.rotation, a.rotation, atol=1e-12)
        assert (b.reference, b.rule, b.n_demonstrations) == (a.reference, a.rule, a.n_demonstrations)


def test_serialised_target_rejects_unknown_keys_and_other_rules():
    demo, _ = pick_place_demo()
    d = extract_target([demo], LIB["plate"], OPEN_PHASE, CFG, RULE).to_dict()
    with pytest.raises(ValueError, match="unknown keys \\['extra'\\]"):
        ReentryTarget.from_dict({**d, "extra": 1})
    with pytest.raises(ValueError, match="rule"):
        ReentryTarget.from_dict({**d, "rule": "hand-picked"})
