"""Object-centric state (Eq. 2), gripper state, demonstrated sets, entry basin and F(s) (Eq. 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from core_synth import CONTACT_OFFSET, R_DOWN, button_demo, pick_place_demo
from hypothesis import given, settings
from hypothesis import strategies as st

from causeway_core.config import BasinConfig, GripperThresholds
from causeway_core.geometry import so3_exp
from causeway_core.state import (
    CLOSED_PHASE,
    OPEN_PHASE,
    EntryBasin,
    closure_from_drive_joint,
    contact_step,
    demonstrated_set,
    executable_set,
    grasp_completion_step,
    gripper_label,
    gripper_state,
    object_centric_state,
)
from causeway_core.tasks import load_task_library

LIB = load_task_library()
CFG = BasinConfig()
TH = CFG.gripper
BOWL = np.array([0.45, 0.0, 0.05])
PLATE = np.array([0.45, 0.3, 0.02])
BUTTON = np.array([0.3, -0.2, 0.05])
OBJECTS = {"bowl": BOWL, "plate": PLATE, "button": BUTTON, "corn": np.array([0.2, 0.3, 0.04])}

OPEN = gripper_state(0.0, 0.0, TH)


def holding(name_pos, closure=0.5):
    return gripper_state(closure, 1.0, TH, previous_closure=closure, tcp_position=name_pos + CONTACT_OFFSET,
                         object_positions=OBJECTS)


# ---------------------------------------------------------------- gripper state


def test_closure_from_drive_joint():
    assert closure_from_drive_joint(0.0) == 0.0
    assert closure_from_drive_joint(0.85) == 1.0
    assert closure_from_drive_joint(0.425) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="drive_joint"):
        closure_from_drive_joint(45.0)  # degrees, not rad


def test_gripper_state_classification():
    g = gripper_state(0.05, 0.0, TH)
    assert g.is_open and not g.holding and gripper_label(g) == "open"
    g = gripper_state(1.0, 1.0, TH)  # closed on nothing: fingers went all the way
    assert not g.is_open and not g.holding and gripper_label(g) == "closed_empty"
    g = holding(BOWL)  # closed command, stalled at 0.5 next to the bowl
    assert g.holding and g.held_object == "bowl" and gripper_label(g) == "holding:bowl"
    g = gripper_state(0.5, 1.0, TH, previous_closure=0.3)  # still moving: not a grasp yet
    assert not g.holding and not g.is_open
    g = gripper_state(0.5, 1.0, TH, previous_closure=0.5, tcp_position=[0, 0, 1.0], object_positions=OBJECTS)
    assert g.holding and g.held_object is None and gripper_label(g) == "holding:?"
    g = gripper_state(0.5, 0.0, TH)  # opening in progress (open command), not open yet
    assert not g.is_open and not g.holding
    with pytest.raises(ValueError, match="closure"):
        gripper_state(1.5, 0.0, TH)


# ---------------------------------------------------------------- ξ^B (Eq. 2)


def test_reference_switches_from_object_to_destination_after_grasp():
    p = BOWL + CONTACT_OFFSET
    xi = object_centric_state(LIB["plate"], p, R_DOWN, OPEN, OBJECTS)
    assert xi.reference == "bowl" and xi.phase == OPEN_PHASE
    np.testing.assert_allclose(xi.relative_position, CONTACT_OFFSET)
    xi = object_centric_state(LIB["plate"], p, R_DOWN, holding(BOWL), OBJECTS)
    assert xi.reference == "plate" and xi.phase == CLOSED_PHASE
    np.testing.assert_allclose(xi.relative_position, p - PLATE)
    # Holding another object does not switch the reference.
    xi = object_centric_state(LIB["plate"], OBJECTS["corn"] + CONTACT_OFFSET, R_DOWN, holding(OBJECTS["corn"]), OBJECTS)
    assert xi.reference == "bowl" and xi.phase == OPEN_PHASE
    # Button: no destination, reference is always the button.
    xi = object_centric_state(LIB["button"], p, R_DOWN, OPEN, OBJECTS)
    assert xi.reference == "button"
    with pytest.raises(KeyError, match="plate"):
        object_centric_state(LIB["plate"], p, R_DOWN, holding(BOWL), {"bowl": BOWL})


# ---------------------------------------------------------------- segmentation and M_B


def test_contact_and_grasp_steps():
    demo, info = pick_place_demo()
    assert contact_step(demo, LIB["plate"], TH) == info["t_contact"]
    assert grasp_completion_step(demo, LIB["plate"], TH) == info["t_grasp"]
    bdemo, binfo = button_demo()
    assert contact_step(bdemo, LIB["button"], TH) == binfo["t_contact"]


def test_demonstrated_sets_per_phase():
    demo, info = pick_place_demo()
    m_open = demonstrated_set([demo], LIB["plate"], OPEN_PHASE, CFG)
    assert len(m_open) == info["t_contact"] + 1 and m_open.reference == "bowl"
    assert set(m_open.gripper_labels) == {"open"}
    np.testing.assert_allclose(m_open.relative_position[-1], CONTACT_OFFSET, atol=1e-12)
    m_closed = demonstrated_set([demo], LIB["plate"], CLOSED_PHASE, CFG)
    assert len(m_closed) == CFG.demonstrated_set.placement_steps and m_closed.reference == "plate"
    assert m_closed.source[0, 1] == info["t_grasp"]
    assert set(m_closed.gripper_labels) == {"holding:bowl"}
    np.testing.assert_allclose(m_closed.relative_position[0], info["contact"] - PLATE, atol=1e-12)
    with pytest.raises(ValueError, match="no grasp"):
        demonstrated_set([button_demo()[0]], LIB["button"], CLOSED_PHASE, CFG)


def test_demo_without_grasp_is_rejected():
    demo, _ = pick_place_demo()
    bad = type(demo)(demo.task, demo.ee_pos, demo.ee_rot, np.zeros(demo.length), np.zeros(demo.length), demo.object_pos)
    with pytest.raises(ValueError, match="never closes"):
        demonstrated_set([bad], LIB["plate"], OPEN_PHASE, CFG)


def test_demonstration_validation():
    demo, _ = pick_place_demo()
    with pytest.raises(ValueError, match="ee_rot"):
        type(demo)(demo.task, demo.ee_pos, demo.ee_rot[:-1], demo.gripper, demo.gripper_cmd, demo.object_pos)
    with pytest.raises(ValueError, match="gripper must be closures"):
        type(demo)(demo.task, demo.ee_pos, demo.ee_rot, demo.gripper * 0.85 * 10, demo.gripper_cmd, demo.object_pos)


# ---------------------------------------------------------------- entry basin S_B(g)

DEMO, INFO = pick_place_demo()
BASIN = EntryBasin.from_demonstrations([DEMO], LIB["plate"], CFG)
TOL = CFG.tolerances
EPS = 1e-4


def state_at(index, dp=np.zeros(3), dR=np.eye(3), gripper=OPEN, objects=OBJECTS):
    """World TCP pose at the index-th open-phase demonstrated state, perturbed."""
    m = BASIN.sets[OPEN_PHASE]
    p = objects["bowl"] + m.relative_position[index] + dp
    R = dR @ m.rotation[index]
    return object_centric_state(LIB["plate"], p, R, gripper, objects)


def perpendicular(v, seed):
    """A unit vector perpendicular to the approach line (world z here) chosen by seed."""
    a = seed * 2 * math.pi
    return np.array([math.cos(a), math.sin(a), 0.0])


@given(st.integers(0, INFO["t_contact"]), st.floats(0.0, 1.0))
@settings(deadline=None, max_examples=40)
def test_position_tolerance_edge(index, seed):
    d = perpendicular(None, seed)
    assert BASIN.contains(state_at(index, dp=(TOL.position_m - EPS) * d)).inside
    check = BASIN.contains(state_at(index, dp=(TOL.position_m + EPS) * d))
    assert not check.inside and check.failing == ("position",)


@given(st.integers(0, INFO["t_contact"]), st.floats(0.0, 1.0))
@settings(deadline=None, max_examples=40)
def test_approach_axis_tolerance_edge(index, seed):
    tilt_axis = perpendicular(None, seed)  # ⟂ to the approach axis (world ∓z): pure tilt, no roll
    inside = BASIN.contains(state_at(index, dR=so3_exp((TOL.approach_axis_rad - EPS) * tilt_axis)))
    assert inside.inside and abs(inside.roll_offset_rad) < 1e-9
    check = BASIN.contains(state_at(index, dR=so3_exp((TOL.approach_axis_rad + EPS) * tilt_axis)))
    assert not check.inside and check.failing == ("approach",)


@given(st.integers(0, INFO["t_contact"]))
@settings(deadline=None, max_examples=30)
def test_roll_tolerance_edges_are_asymmetric(index):
    z = R_DOWN[:, 2]
    for rho, inside in (
        (TOL.roll_positive_rad - EPS, True),
        (TOL.roll_positive_rad + EPS, False),
        (-TOL.roll_negative_rad + EPS, True),
        (-TOL.roll_negative_rad - EPS, False),
    ):
        check = BASIN.contains(state_at(index, dR=so3_exp(rho * z)))
        assert check.inside is inside, (rho, check)
        assert check.roll_offset_rad == pytest.approx(rho, abs=1e-9)
        if not inside:
            assert check.failing == ("roll",)


def test_gripper_component_is_discrete():
    check = BASIN.contains(state_at(5, gripper=gripper_state(1.0, 1.0, TH)))  # closed, empty
    assert not check.inside and check.failing == ("gripper",)
    # Holding another object (corn) at a demonstrated approach pose: outside, gripper fails.
    objs = dict(OBJECTS)
    g = gripper_state(0.5, 1.0, TH, previous_closure=0.5, tcp_position=BOWL + CONTACT_OFFSET,
                      object_positions={"corn": BOWL + CONTACT_OFFSET})
    check = BASIN.contains(state_at(INFO["t_contact"], gripper=g, objects=objs))
    assert not check.inside and "gripper" in check.failing


def test_closed_phase_basin():
    m = BASIN.sets[CLOSED_PHASE]
    p = PLATE + m.relative_position[3]
    objs = dict(OBJECTS, bowl=p - CONTACT_OFFSET)
    g = gripper_state(0.5, 1.0, TH, previous_closure=0.5, tcp_position=p, object_positions=objs)
    xi = object_centric_state(LIB["plate"], p, m.rotation[3], g, objs)
    assert xi.phase == CLOSED_PHASE and BASIN.contains(xi).inside
    # The same pose with an open hand and the bowl elsewhere is tested against the open branch.
    away = dict(OBJECTS, bowl=BOWL + np.array([0.2, 0.2, 0.0]))
    check = BASIN.contains(object_centric_state(LIB["plate"], p, m.rotation[3], OPEN, away))
    assert check.phase == OPEN_PHASE and not check.inside and check.failing == ("position",)
    # Opened right above the bowl it just lifted (hand at a demonstrated approach pose): inside
    # the open branch — the state is compatible with re-grasping.
    assert BASIN.contains(object_centric_state(LIB["plate"], p, m.rotation[3], OPEN, objs)).inside


def test_basin_follows_the_object():
    moved = dict(OBJECTS, bowl=BOWL + np.array([0.1, -0.05, 0.0]))
    assert BASIN.contains(state_at(10, objects=moved)).inside


def test_several_failures_reported():
    check = BASIN.contains(state_at(10, dp=np.array([0.05, 0.0, 0.0]), dR=so3_exp(0.6 * R_DOWN[:, 2])))
    assert set(check.failing) == {"position", "roll"}


def test_button_basin_has_no_closed_phase():
    bdemo, _ = button_demo(button_pos=BUTTON)
    basin = EntryBasin.from_demonstrations([bdemo], LIB["button"], CFG)
    assert set(basin.sets) == {OPEN_PHASE}
    assert basin.contains(object_centric_state(LIB["button"], BUTTON + CONTACT_OFFSET, R_DOWN, OPEN, OBJECTS)).inside


# ---------------------------------------------------------------- F(s) (Eq. 3)


def test_executable_set_contracts_along_an_approach():
    """Two tasks demonstrated from the same start pose: both executable there; midway along the
    plate approach only the plate task remains."""
    start = np.array([0.40, -0.1, 0.40])
    plate_demo, _ = pick_place_demo(obj_pos=BOWL, dest_pos=PLATE, approach_dir=start - (BOWL + CONTACT_OFFSET),
                                    n_approach=int(round(np.linalg.norm(start - BOWL - CONTACT_OFFSET) / 0.01)))
    n_b = int(round(np.linalg.norm(start - BUTTON - CONTACT_OFFSET) / 0.01))
    bdemo, _ = button_demo(button_pos=BUTTON, approach_dir=start - (BUTTON + CONTACT_OFFSET), n_approach=n_b)
    basins = {
        "plate": EntryBasin.from_demonstrations([plate_demo], LIB["plate"], CFG),
        "button": EntryBasin.from_demonstrations([bdemo], LIB["button"], CFG),
    }
    at_start = plate_demo.ee_pos[0]
    assert np.linalg.norm(at_start - bdemo.ee_pos[0]) < 0.02  # same start (up to rounding)
    assert executable_set(basins, LIB, at_start, R_DOWN, OPEN, OBJECTS) == ("button", "plate")
    mid = plate_demo.ee_pos[len(plate_demo.ee_pos) // 4 + 10]
    assert executable_set(basins, LIB, mid, R_DOWN, OPEN, OBJECTS) == ("plate",)
    closed = gripper_state(1.0, 1.0, TH)
    assert executable_set(basins, LIB, at_start, R_DOWN, closed, OBJECTS) == ()


def test_a_partial_close_command_reached_is_not_a_grasp():
    from causeway_core.config import BasinConfig
    from causeway_core.state import gripper_state

    th = BasinConfig().gripper
    reached = gripper_state(0.6, 0.6, th, previous_closure=0.6)  # told 0.6, at 0.6: empty
    assert not reached.holding
    blocked = gripper_state(0.4, 0.6, th, previous_closure=0.4)  # told 0.6, stuck at 0.4
    assert blocked.holding
    assert gripper_state(0.5, 1.0, th, previous_closure=0.5).holding  # full close blocked
    assert not gripper_state(0.95, 1.0, th, previous_closure=0.95).holding
