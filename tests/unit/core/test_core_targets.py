"""The T* rule on synthetic demonstrations with a known answer; T0 (Eq. 17); neighbourhood;
serialisation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from core_synth import CONTACT_OFFSET, R_DOWN, STEP, button_demo, pick_place_demo

from causeway_core.config import BasinConfig, Neighbourhood, TargetRuleConfig
from causeway_core.geometry import so3_exp, so3_log
from causeway_core.state import CLOSED_PHASE, OPEN_PHASE, demonstrated_set
from causeway_core.targets import (
    HALF_TURN,
    ReentryTarget,
    TargetRuleError,
    TaskTargets,
    extract_target,
    extract_task_targets,
    in_neighbourhood,
    prepoint,
)
from causeway_core.tasks import load_task_library

LIB = load_task_library()
CFG = BasinConfig()
RULE = TargetRuleConfig()
ONE_DEMO = TargetRuleConfig(min_demonstrations=1)


def rot_close(A, B, atol=1e-9):
    return np.linalg.norm(so3_log(A @ B.T)) < atol


RULE_AT_13 = TargetRuleConfig(approach_offset_m=0.125, placement_offset_m=0.05)  # first visited step >= is 0.13 m


def test_open_phase_target_is_the_visited_medoid():
    """Five demos approach along different directions; the candidates are the visited states
    0.13 m before contact (the first >= 0.125 m at 0.01 m per step); T* is the central one
    (straight down), exactly a visited state, with its source and full support."""
    dirs = [(0, 0, 1), (0.1, 0, 1), (-0.1, 0, 1), (0, 0.1, 1), (0, -0.1, 1)]
    demos = [pick_place_demo(approach_dir=d)[0] for d in dirs]
    t = extract_target(demos, LIB["plate"], OPEN_PHASE, CFG, RULE_AT_13)
    assert t.reference == "bowl" and t.n_demonstrations == 5 and t.n_short == 0
    np.testing.assert_allclose(t.offset, CONTACT_OFFSET + [0.0, 0.0, 0.13], atol=1e-12)
    assert rot_close(t.rotation, R_DOWN)
    assert t.source == (0, 30 - 13) and t.gripper_label == "open" and t.gripper_closure == 0.0
    assert t.support == 1.0 and t.position_spread_m > 0.0
    p_star, _ = t.world_pose({"bowl": np.array([0.1, 0.2, 0.3])})  # it follows the object
    np.testing.assert_allclose(p_star, [0.1, 0.2, 0.3] + t.offset)


@pytest.mark.parametrize("seed", range(5))
def test_target_is_always_a_state_of_the_demonstrated_set(seed):
    """Whatever the demos, T* (offset, R*) is an element of M_B — never an average."""
    rng = np.random.default_rng(seed)
    demos = [pick_place_demo(approach_dir=(*rng.normal(0, 0.2, 2), 1.0), rot_rate=rng.normal(0, 0.005, 3),
                             obj_pos=(0.45 + rng.normal(0, 0.02), rng.normal(0, 0.02), 0.05))[0] for _ in range(7)]
    t = extract_target(demos, LIB["plate"], OPEN_PHASE, CFG, RULE)
    M = demonstrated_set(demos, LIB["plate"], OPEN_PHASE, CFG)
    i = int(np.flatnonzero((M.source == t.source).all(axis=1))[0])
    np.testing.assert_allclose(t.offset, M.relative_position[i], atol=0)
    np.testing.assert_allclose(t.rotation, M.rotation[i], atol=1e-12)


def test_half_turn_modes_are_one_grasp_but_other_yaw_modes_are_refused():
    """Demos half of which turn the hand by pi about its approach axis (the parallel gripper's
    symmetry): one mode, T* is one of the visited orientations (the Karcher mean of the two
    would sit pi/2 from both). Half turned by pi/2 instead: bimodal, the task is refused."""
    flipped = R_DOWN @ HALF_TURN
    demos = [pick_place_demo(R_base=R, obj_pos=(0.45, 0.01 * i, 0.05))[0]
             for i, R in enumerate([R_DOWN, flipped] * 3)]
    t = extract_target(demos, LIB["plate"], OPEN_PHASE, CFG, RULE)
    assert t.support == 1.0 and t.rotation_spread_rad < 1e-9
    assert rot_close(t.rotation, R_DOWN) or rot_close(t.rotation, flipped)
    quarter = R_DOWN @ so3_exp([0.0, 0.0, math.pi / 2])
    demos = [pick_place_demo(R_base=R, obj_pos=(0.45, 0.01 * i, 0.05))[0]
             for i, R in enumerate([R_DOWN, quarter] * 3)]
    with pytest.raises(TargetRuleError, match="task 'plate' \\(open phase\\).*agree on no re-entry state"):
        extract_target(demos, LIB["plate"], OPEN_PHASE, CFG, RULE)


def test_too_few_demonstrations_are_refused():
    demos = [pick_place_demo()[0] for _ in range(RULE.min_demonstrations - 1)]
    with pytest.raises(TargetRuleError, match="task 'plate'.*at least"):
        extract_target(demos, LIB["plate"], OPEN_PHASE, CFG, RULE)


def test_closed_phase_target_is_a_visited_placement_state():
    """After grasp completion the hand lifts 0.015 m per step: the first visited state >= 0.05 m
    from the grasp is 0.06 m up; relative to d_B, the medoid of the five destinations."""
    dests = [(0.45, 0.3, 0.02), (0.46, 0.3, 0.02), (0.44, 0.3, 0.02), (0.45, 0.31, 0.02), (0.45, 0.29, 0.02)]
    demos, infos = zip(*(pick_place_demo(dest_pos=q) for q in dests))
    t = extract_target(list(demos), LIB["plate"], CLOSED_PHASE, CFG, RULE)
    assert t.reference == "plate" and t.gripper_label == "holding:bowl" and t.gripper_closure == 1.0
    np.testing.assert_allclose(t.offset, infos[0]["contact"] + [0, 0, 0.06] - np.asarray(dests[0]), atol=1e-12)
    assert rot_close(t.rotation, R_DOWN)


def test_short_demo_uses_its_farthest_state_and_says_so():
    demo, info = pick_place_demo(n_approach=5)  # only 0.05 m of approach
    t = extract_target([demo], LIB["plate"], OPEN_PHASE, CFG, ONE_DEMO)
    assert t.n_short == 1
    np.testing.assert_allclose(t.offset, CONTACT_OFFSET + 5 * STEP * info["u"], atol=1e-12)


def test_button_has_only_an_open_target_in_its_demonstrated_gripper_state():
    """A press task's demos that travel with the fingers closed give a closed-empty T*."""
    demo, info = button_demo()
    tt = extract_task_targets([demo], LIB["button"], CFG, ONE_DEMO)
    assert set(tt.targets) == {OPEN_PHASE} and tt[OPEN_PHASE].gripper_label == "open"
    np.testing.assert_allclose(tt[OPEN_PHASE].offset, CONTACT_OFFSET + 0.12 * info["u"], atol=1e-12)
    closed = dataclasses.replace(demo, gripper=np.ones(demo.length), gripper_cmd=np.ones(demo.length))
    t = extract_target([closed], LIB["button"], OPEN_PHASE, CFG, ONE_DEMO)
    assert t.gripper_label == "closed_empty" and t.gripper_closure == 1.0
    with pytest.raises(ValueError, match="no grasp"):
        extract_target([demo], LIB["button"], CLOSED_PHASE, CFG, ONE_DEMO)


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
    tt = extract_task_targets([demo], LIB["plate"], CFG, ONE_DEMO)
    path = tmp_path / f"plate_targets{suffix}"
    tt.save(path)
    back = TaskTargets.load(path)
    assert set(back.targets) == {OPEN_PHASE, CLOSED_PHASE}
    for ph in back.targets:
        a, b = tt[ph], back[ph]
        np.testing.assert_allclose(b.offset, a.offset, atol=1e-15)
        assert rot_close(b.rotation, a.rotation, atol=1e-12)
        assert (b.reference, b.rule, b.n_demonstrations, b.gripper_label, b.support, b.source) == \
            (a.reference, a.rule, a.n_demonstrations, a.gripper_label, a.support, a.source)


def test_serialised_target_rejects_unknown_keys_and_other_rules():
    demo, _ = pick_place_demo()
    d = extract_target([demo], LIB["plate"], OPEN_PHASE, CFG, ONE_DEMO).to_dict()
    with pytest.raises(ValueError, match="unknown keys \\['extra'\\]"):
        ReentryTarget.from_dict({**d, "extra": 1})
    with pytest.raises(ValueError, match="rule"):
        ReentryTarget.from_dict({**d, "rule": "hand-picked"})
