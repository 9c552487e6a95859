"""Scripted traces through the Sec. IV-B schedule: every transition, re-open, closed-gripper
branch, dwell expiry, early handoff, BARE cases, roll taper in the gains."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from core_synth import CONTACT_OFFSET, R_DOWN, pick_place_demo

from causeway_core.config import BasinConfig, GainProfile, ScheduleConfig
from causeway_core.geometry import so3_exp
from causeway_core.schedule import EngagementSchedule, Phase
from causeway_core.state import CLOSED_PHASE, OPEN_PHASE, EntryBasin, gripper_state
from causeway_core.targets import ReentryTarget, TaskTargets, prepoint
from causeway_core.tasks import load_task_library

LIB = load_task_library()
TH = BasinConfig().gripper
CFG = ScheduleConfig()
GAINS = GainProfile("test", position=2.0, approach=1.0, roll_max=0.5, gripper=3.0)
BOWL = np.array([0.45, 0.0, 0.05])
PLATE = np.array([0.45, 0.3, 0.02])
CORN = np.array([0.2, 0.3, 0.04])
OBJ = {"bowl": BOWL, "plate": PLATE, "corn": CORN, "drawer": np.array([0.1, 0.4, 0.1])}
OPEN_OFFSET = np.array([0.0, 0.0, 0.14])  # p* − p_bowl
CLOSED_OFFSET = np.array([0.0, 0.0, 0.15])  # p* − p_plate (closed branch)
Z = R_DOWN[:, 2]


def target(phase, ref, offset):
    return ReentryTarget("plate", phase, ref, offset, R_DOWN, "contact-distance-karcher-v1", 0.12, 1, 0, 0.0, 0.0)


TARGETS = TaskTargets("plate", {OPEN_PHASE: target(OPEN_PHASE, "bowl", OPEN_OFFSET),
                                CLOSED_PHASE: target(CLOSED_PHASE, "plate", CLOSED_OFFSET)})
P_STAR = BOWL + OPEN_OFFSET
P0 = prepoint(P_STAR, R_DOWN, CFG.prepoint_distance_m)
FAR = np.array([0.2, -0.25, 0.45])
OPEN = gripper_state(0.0, 0.0, TH)
CLOSED_EMPTY = gripper_state(1.0, 1.0, TH)


def holding_at(p, name="bowl"):
    objs = dict(OBJ)
    objs[name] = p - CONTACT_OFFSET
    return gripper_state(0.5, 1.0, TH, previous_closure=0.5, tcp_position=p, object_positions=objs), objs


def sched(cfg=CFG, basin=None, task="plate"):
    return EngagementSchedule(LIB[task], TARGETS, GAINS, cfg, basin)


def test_full_return_prepoint_approach_dwell_handoff():
    s = sched()
    start_R = so3_exp([0.3, 0.0, 0.0]) @ so3_exp(0.7 * Z) @ R_DOWN  # tilted and rolled
    out = s.step(FAR, start_R, OPEN, OBJ)  # the switch step
    assert out.step == 0 and out.phase is Phase.PREPOINT and out.branch == OPEN_PHASE
    assert set(out.gains) == {"position", "approach", "roll"}
    assert out.gains["position"] == 2.0 and out.gains["approach"] == 1.0
    assert out.gains["roll"] == pytest.approx(GAINS.roll_max)  # |r| ≈ 0.7 > κ: saturated
    np.testing.assert_allclose(out.position_target, P0)
    np.testing.assert_allclose(out.e_p, P0 - FAR)
    np.testing.assert_allclose(out.orientation_target, R_DOWN)
    # Arrive at p0 aligned (|r| = 0 < γ): the position target switches to p* on this step.
    out = s.step(P0, R_DOWN, OPEN, OBJ)
    assert out.phase is Phase.APPROACH
    np.testing.assert_allclose(out.position_target, P_STAR)
    assert "roll" not in out.gains  # r = 0 is inside the dead band
    out = s.step(P_STAR + [0, 0, 0.04], R_DOWN, OPEN, OBJ)  # 4 cm out: not yet in the neighbourhood
    assert out.phase is Phase.APPROACH and not out.in_neighbourhood
    rolled = so3_exp(0.2 * Z) @ R_DOWN  # roll is not part of the neighbourhood, and off in the dwell
    for k in range(CFG.n_dwell):
        out = s.step(P_STAR + [0, 0, 0.01], rolled, OPEN, OBJ)
        assert out.phase is Phase.DWELL, k
        assert set(out.gains) == {"position", "approach"}
        np.testing.assert_allclose(out.position_target, P_STAR)
    out = s.step(P_STAR, R_DOWN, OPEN, OBJ)  # N_d dwell steps done
    assert out.phase is Phase.HANDOFF and not out.write_active and out.position_target is None
    for _ in range(3):  # absorbing, even far away
        out = s.step(FAR, np.eye(3), CLOSED_EMPTY, OBJ)
        assert out.phase is Phase.HANDOFF and dict(out.gains) == {}


def test_gamma_switch_waits_n_gamma_steps_when_roll_is_large():
    s = sched()
    s.step(FAR, np.eye(3), OPEN, OBJ)
    rolled = so3_exp(0.5 * Z) @ R_DOWN  # |r| = 0.5 ≥ γ = 0.3
    for k in range(CFG.n_gamma + 1):
        out = s.step(P0, rolled, OPEN, OBJ)
        assert out.phase is Phase.PREPOINT, k
        assert out.r == pytest.approx(-0.5, abs=1e-9)
        np.testing.assert_allclose(out.position_target, P0)
    out = s.step(P0, rolled, OPEN, OBJ)  # N_γ further steps after reaching p0
    assert out.phase is Phase.APPROACH


def test_gamma_switch_as_soon_as_roll_drops_below_gamma():
    s = sched()
    s.step(FAR, np.eye(3), OPEN, OBJ)
    for _ in range(5):
        assert s.step(P0, so3_exp(0.5 * Z) @ R_DOWN, OPEN, OBJ).phase is Phase.PREPOINT
    # Reached is latched: moving slightly off p0 no longer matters; |r| < γ switches.
    out = s.step(P0 + [0.03, 0, 0], so3_exp(0.29 * Z) @ R_DOWN, OPEN, OBJ)
    assert out.phase is Phase.APPROACH


def test_prepoint_needs_position_and_axis():
    s = sched(cfg=ScheduleConfig(n_gamma=0))
    s.step(FAR, np.eye(3), OPEN, OBJ)
    tilted = so3_exp([0.3, 0.0, 0.0]) @ R_DOWN  # 17° off axis > prepoint_axis_deg = 10°
    assert s.step(P0, tilted, OPEN, OBJ).phase is Phase.PREPOINT
    assert s.step(P0 + [0.025, 0, 0], R_DOWN, OPEN, OBJ).phase is Phase.PREPOINT
    assert s.step(P0 + [0.015, 0, 0], R_DOWN, OPEN, OBJ).phase is Phase.APPROACH


def test_roll_gain_is_tapered():
    s = sched()
    for r in (0.01, 0.15, 0.6):
        out = s.step(FAR, so3_exp(-r * Z) @ R_DOWN, OPEN, OBJ)
        expected = 0.0 if r <= CFG.roll_deadband_rad else GAINS.roll_max * min(1.0, r / CFG.roll_kappa_rad)
        assert out.gains.get("roll", 0.0) == pytest.approx(expected)
        assert out.r == pytest.approx(r, abs=1e-9)


def test_release_when_holding_another_object_then_return():
    s = sched()
    g, objs = holding_at(FAR, "corn")
    assert g.holding and g.held_object == "corn"
    out = s.step(FAR, np.eye(3), g, objs)
    assert out.phase is Phase.RELEASE and dict(out.gains) == {"gripper": 3.0}
    assert out.position_target is None
    np.testing.assert_allclose(out.e_p, P0 - FAR)  # errors still reported for the status topic
    half = gripper_state(0.3, 0.0, TH)  # opening 0.7 ≤ ḡ = 0.8: still releasing
    assert s.step(FAR, np.eye(3), half, objs).phase is Phase.RELEASE
    out = s.step(FAR, np.eye(3), gripper_state(0.15, 0.0, TH), objs)  # opening 0.85 > ḡ
    assert out.phase is Phase.PREPOINT and "gripper" not in out.gains


def test_release_when_closed_empty_at_the_switch():
    s = sched()
    assert s.step(FAR, np.eye(3), CLOSED_EMPTY, OBJ).phase is Phase.RELEASE


def test_closure_outside_the_neighbourhood_reopens_then_resumes():
    s = sched()
    s.step(FAR, np.eye(3), OPEN, OBJ)
    assert s.step(P0, R_DOWN, OPEN, OBJ).phase is Phase.APPROACH
    mid = (P0 + P_STAR) / 2 + [0.05, 0, 0]
    out = s.step(mid, R_DOWN, CLOSED_EMPTY, OBJ)  # the policy closes too early
    assert out.phase is Phase.RELEASE and dict(out.gains) == {"gripper": 3.0}
    assert s.step(mid, R_DOWN, gripper_state(0.5, 0.0, TH), OBJ).phase is Phase.RELEASE
    out = s.step(mid, R_DOWN, OPEN, OBJ)  # reopened: the return continues where it was
    assert out.phase is Phase.APPROACH
    np.testing.assert_allclose(out.position_target, P_STAR)


def test_early_handoff_after_two_consecutive_grasp_steps_in_the_neighbourhood():
    s = sched()
    s.step(FAR, np.eye(3), OPEN, OBJ)
    s.step(P0, R_DOWN, OPEN, OBJ)
    p = P_STAR + [0, 0, -0.01]
    assert s.step(p, R_DOWN, OPEN, OBJ).phase is Phase.DWELL
    g, objs = holding_at(p)
    # Fingers still moving inside the neighbourhood: no re-open, no grasp count.
    assert s.step(p, R_DOWN, gripper_state(0.5, 1.0, TH, previous_closure=0.3), OBJ).phase is Phase.DWELL
    # holding_at moves the bowl into the hand; T* stays where the bowl was when the fingers
    # closed (the schedule freezes the open-branch reference while the gripper is closed).
    assert s.step(p, R_DOWN, g, objs).phase is Phase.DWELL  # 1st grasp step
    out = s.step(p, R_DOWN, g, objs)  # 2nd consecutive grasp step
    assert out.phase is Phase.HANDOFF and "early handoff" in out.reason


def test_interrupted_grasp_does_not_hand_off_early():
    s = sched()
    s.step(FAR, np.eye(3), OPEN, OBJ)
    s.step(P0, R_DOWN, OPEN, OBJ)
    p = P_STAR
    g, objs = holding_at(p)
    assert s.step(p, R_DOWN, OPEN, OBJ).phase is Phase.DWELL
    assert s.step(p, R_DOWN, g, objs).phase is Phase.DWELL
    assert s.step(p, R_DOWN, OPEN, OBJ).phase is Phase.DWELL
    assert s.step(p, R_DOWN, g, objs).phase is Phase.DWELL  # count restarted at 1


def test_dwell_expiry_counts_steps_even_outside_the_neighbourhood():
    cfg = ScheduleConfig(n_dwell=3)
    s = sched(cfg)
    s.step(FAR, np.eye(3), OPEN, OBJ)
    s.step(P0, R_DOWN, OPEN, OBJ)
    assert s.step(P_STAR, R_DOWN, OPEN, OBJ).phase is Phase.DWELL
    assert s.step(P_STAR + [0.05, 0, 0], R_DOWN, OPEN, OBJ).phase is Phase.DWELL
    assert s.step(P_STAR, R_DOWN, OPEN, OBJ).phase is Phase.DWELL
    assert s.step(P_STAR, R_DOWN, OPEN, OBJ).phase is Phase.HANDOFF


def test_zero_dwell_hands_off_on_entry():
    s = sched(ScheduleConfig(n_dwell=0))
    s.step(FAR, np.eye(3), OPEN, OBJ)
    s.step(P0, R_DOWN, OPEN, OBJ)
    assert s.step(P_STAR, R_DOWN, OPEN, OBJ).phase is Phase.HANDOFF


def test_closed_gripper_branch_uses_the_placement_target():
    s = sched(ScheduleConfig(n_dwell=2))
    g, objs = holding_at(FAR)
    out = s.step(FAR, R_DOWN, g, objs)
    assert out.phase is Phase.PREPOINT and out.branch == CLOSED_PHASE
    p_star = PLATE + CLOSED_OFFSET
    p0 = prepoint(p_star, R_DOWN, CFG.prepoint_distance_m)
    np.testing.assert_allclose(out.position_target, p0)
    np.testing.assert_allclose(out.p_star, p_star)
    g, objs = holding_at(p0)
    assert s.step(p0, R_DOWN, g, objs).phase is Phase.APPROACH
    g, objs = holding_at(p_star)
    # Holding o_B inside the neighbourhood is the normal state here: no early handoff.
    assert s.step(p_star, R_DOWN, g, objs).phase is Phase.DWELL
    assert s.step(p_star, R_DOWN, g, objs).phase is Phase.DWELL
    assert s.step(p_star, R_DOWN, g, objs).phase is Phase.HANDOFF


def test_closed_branch_falls_back_when_the_object_is_lost():
    s = sched()
    g, objs = holding_at(FAR)
    assert s.step(FAR, R_DOWN, g, objs).branch == CLOSED_PHASE
    out = s.step(FAR, R_DOWN, OPEN, OBJ)  # dropped it
    assert out.phase is Phase.PREPOINT and out.branch == OPEN_PHASE
    np.testing.assert_allclose(out.position_target, P0)
    s = sched()
    s.step(FAR, R_DOWN, g, objs)
    out = s.step(FAR, R_DOWN, CLOSED_EMPTY, OBJ)  # slipped out, fingers shut
    assert out.phase is Phase.RELEASE and out.branch == OPEN_PHASE


def test_target_follows_the_object():
    s = sched()
    moved = dict(OBJ, bowl=BOWL + [0.1, 0.0, 0.0])
    out = s.step(FAR, np.eye(3), OPEN, moved)
    np.testing.assert_allclose(out.p_star, BOWL + [0.1, 0.0, 0.0] + OPEN_OFFSET)


def test_unknown_instruction_stays_bare():
    s = EngagementSchedule(None, None, GAINS, CFG, None)
    for _ in range(3):
        out = s.step(FAR, np.eye(3), OPEN, OBJ)
        assert out.phase is Phase.BARE and not out.write_active
        assert out.e_p is None and out.p_star is None and out.branch is None


def test_already_inside_the_basin_at_the_switch_stays_bare():
    demo, info = pick_place_demo(obj_pos=BOWL)
    basin = EntryBasin.from_demonstrations([demo], LIB["plate"], BasinConfig())
    s = sched(basin=basin)
    p = demo.ee_pos[info["t_contact"] - 8]
    out = s.step(p, R_DOWN, OPEN, OBJ)
    assert out.phase is Phase.BARE and not out.write_active and "inside" in out.reason
    assert s.step(FAR, np.eye(3), OPEN, OBJ).phase is Phase.BARE  # decided once, at the switch
    # Outside the basin at the switch: the write engages.
    assert sched(basin=basin).step(FAR, np.eye(3), OPEN, OBJ).phase is Phase.PREPOINT


def test_mismatched_inputs_rejected():
    with pytest.raises(ValueError, match="targets are for"):
        EngagementSchedule(LIB["corn"], TARGETS, GAINS, CFG)
    with pytest.raises(ValueError, match="closed-phase target"):
        EngagementSchedule(LIB["plate"], TaskTargets("plate", {OPEN_PHASE: TARGETS[OPEN_PHASE]}), GAINS, CFG)


BUTTON = np.array([0.26, -0.12, 0.04])
BUTTON_TARGETS = TaskTargets("button", {OPEN_PHASE: ReentryTarget(
    "button", OPEN_PHASE, "button", np.array([0.0, 0.0, 0.11]), R_DOWN, "contact-distance-karcher-v1",
    0.12, 1, 0, 0.0, 0.0)})


def test_press_task_keeps_a_closed_empty_hand_but_releases_a_held_object():
    objs = dict(OBJ, button=BUTTON)
    s = EngagementSchedule(LIB["button"], BUTTON_TARGETS, GAINS, CFG, None)
    out = s.step(FAR, R_DOWN, CLOSED_EMPTY, objs)  # closed empty: how the button demos press
    assert out.phase is Phase.PREPOINT
    assert s.step(FAR + [0.02, 0, 0], R_DOWN, CLOSED_EMPTY, objs).phase is Phase.PREPOINT  # no re-open
    g, held = holding_at(FAR)  # the bowl in the hand: it must go first
    s2 = EngagementSchedule(LIB["button"], BUTTON_TARGETS, GAINS, CFG, None)
    out = s2.step(FAR, R_DOWN, g, dict(held, button=BUTTON))
    assert out.phase is Phase.RELEASE and dict(out.gains) == {"gripper": GAINS.gripper}
    # fingers stalled short of the command with no object within reach: not a held o_A
    stalled = gripper_state(0.6, 0.9, TH, previous_closure=0.6, tcp_position=FAR, object_positions=objs)
    assert stalled.holding and stalled.held_object is None
    s3 = EngagementSchedule(LIB["button"], BUTTON_TARGETS, GAINS, CFG, None)
    assert s3.step(FAR, R_DOWN, stalled, objs).phase is Phase.PREPOINT
    assert s3.step(FAR + [0.02, 0, 0], R_DOWN, stalled, objs).phase is Phase.PREPOINT


def test_hold_open_option_adds_the_gripper_channel_to_the_open_return_only():
    """hold_open: PREPOINT, APPROACH and DWELL toward an open-hand T* carry α_g too; a T* whose
    demonstrated hand is closed (a press task) does not; the default profile never."""
    hold = dataclasses.replace(GAINS, hold_open=True)
    s = EngagementSchedule(LIB["plate"], TARGETS, hold, CFG, None)
    out = s.step(FAR, R_DOWN, OPEN, OBJ)
    assert out.phase is Phase.PREPOINT and out.gains["gripper"] == GAINS.gripper and "position" in out.gains
    assert s.step(P0, R_DOWN, OPEN, OBJ).phase is Phase.APPROACH
    out = s.step(P_STAR + [0, 0, 0.01], R_DOWN, OPEN, OBJ)
    assert out.phase is Phase.DWELL and set(out.gains) == {"position", "approach", "gripper"}
    assert "gripper" not in sched().step(FAR, R_DOWN, OPEN, OBJ).gains
    closed_t = dataclasses.replace(BUTTON_TARGETS[OPEN_PHASE], gripper_label="closed_empty")
    b = EngagementSchedule(LIB["button"], TaskTargets("button", {OPEN_PHASE: closed_t}), hold, CFG, None)
    assert "gripper" not in b.step(FAR, R_DOWN, OPEN, dict(OBJ, button=BUTTON)).gains


def test_position_taper_option_scales_the_position_gain_near_its_target():
    taper = dataclasses.replace(GAINS, position_taper_m=0.05)
    s = EngagementSchedule(LIB["plate"], TARGETS, taper, CFG, None)
    assert s.step(FAR, R_DOWN, OPEN, OBJ).gains["position"] == GAINS.position  # far: untapered
    s.step(P0, R_DOWN, OPEN, OBJ)  # p0 reached: target p*
    out = s.step(P_STAR + [0, 0, 0.02], R_DOWN, OPEN, OBJ)
    assert out.gains["position"] == pytest.approx(GAINS.position * 0.02 / 0.05)
    assert taper.options == ("position_taper",) and GAINS.options == ()


def test_handoff_inside_option_hands_over_only_from_inside_with_the_demonstrated_gripper():
    """handoff_inside: a closed empty hand at an open-hand T*'s pose is outside (re-open), the
    dwell counts steps inside only and leaving it resumes APPROACH; the paper's rule (default)
    dwells through both and hands over after N_d steps from the entry."""
    inside = dataclasses.replace(GAINS, handoff_inside=True)
    near, away = P_STAR + [0, 0, 0.01], P_STAR + [0, 0, 0.05]

    def to_approach(s):
        s.step(FAR, R_DOWN, OPEN, OBJ)
        assert s.step(P0, R_DOWN, OPEN, OBJ).phase is Phase.APPROACH

    paper = sched()
    to_approach(paper)
    out = paper.step(near, R_DOWN, CLOSED_EMPTY, OBJ)
    assert out.phase is Phase.DWELL and out.in_neighbourhood  # a closure inside waits
    opt = EngagementSchedule(LIB["plate"], TARGETS, inside, CFG, None)
    to_approach(opt)
    out = opt.step(near, R_DOWN, CLOSED_EMPTY, OBJ)
    assert out.phase is Phase.RELEASE and not out.in_neighbourhood and dict(out.gains) == {"gripper": GAINS.gripper}
    out = opt.step(near, R_DOWN, OPEN, OBJ)  # re-opened: the dwell starts inside
    assert out.phase is Phase.DWELL and out.in_neighbourhood

    # The dwell: leaving it returns to APPROACH (roll on again), the count of steps inside resumes.
    paper_steps, opt_steps = [], []
    for k in range(CFG.n_dwell + 3):
        p = away if k in (3, 4) else near
        paper_steps.append(paper.step(p, R_DOWN, OPEN, OBJ).phase)
        opt_steps.append(opt.step(p, R_DOWN, OPEN, OBJ).phase)
    assert paper_steps.index(Phase.HANDOFF) == CFG.n_dwell - 1  # N_d steps from the entry, inside or not
    assert opt_steps[3:5] == [Phase.APPROACH, Phase.APPROACH]
    assert opt_steps.index(Phase.HANDOFF) == CFG.n_dwell + 1  # two steps outside: two steps later
    assert inside.options == ("handoff_inside",)
