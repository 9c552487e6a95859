"""The safety envelope (causeway_core.safety), property by property: whatever it accepts obeys every
limit and goes where the command went (rate-limited along its own direction at most); whatever it
rejects is replaced by a hold at the measured joints and counted under its cause; each rejection
cause fires on its own violation; targets inside the margin band are clamped to it; an IK target
that did not converge is never sent; acceleration is limited against the last accepted command
(zero after a hold); a policy that keeps asking for more than the velocity limit is slowed, never
frozen."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from causeway_core.safety import CAUSES, RejectionLog, SafetyConfig, SafetyEnvelope, WorkspaceBox

LOWER = np.array([-6.28, -2.059, -3.927, -6.28, -1.69297, -6.28])
UPPER = np.array([6.28, 2.0944, 0.19198, 6.28, 3.14159, 6.28])
MID = np.array([0.0, -0.6, -0.8, 0.0, 1.4, 0.0])
# A linear stand-in for the TCP: x, y, z move 0.1 m per rad of joints 1, 4, 6 (the ±2π ones), centred
# in the box at MID.
TCP_JOINTS = (0, 3, 5)
JAC = np.zeros((3, 6))
for _axis, _j in enumerate(TCP_JOINTS):
    JAC[_axis, _j] = 0.1
CENTRE = np.array([0.4, 0.0, 0.3])


def fk(q):
    return CENTRE + JAC @ (np.asarray(q) - MID), np.eye(3)


def config(**kw) -> SafetyConfig:
    base = dict(workspace=WorkspaceBox((0.1, 0.7), (-0.3, 0.3), (0.05, 0.55)), joint_limit_margin_rad=0.02,
                max_joint_velocity_rad_s=1.0, max_joint_acceleration_rad_s2=10.0, max_joint_step_rad=0.15,
                max_tcp_step_m=0.04)
    base.update(kw)
    return SafetyConfig(**base)


def envelope(**kw) -> SafetyEnvelope:
    return SafetyEnvelope(config(**kw), LOWER, UPPER, fk, RejectionLog())


joint_vec = st.lists(st.floats(-0.2, 0.2, allow_nan=False), min_size=6, max_size=6).map(np.array)
dts = st.sampled_from([0.01, 0.05, 0.1, 0.2])
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------ what is accepted obeys every limit


@SETTINGS
@given(offset=joint_vec, step=joint_vec, v_prev=joint_vec.map(lambda v: 5 * v), dt=dts)
def test_accepted_commands_obey_every_limit_and_rejected_ones_hold(offset, step, v_prev, dt):
    env = envelope()
    cfg = env.config
    q_now = MID + 5 * offset
    verdict = env.check(q_now, q_now + step, dt, v_previous=v_prev)
    if verdict.accepted:
        q = verdict.command
        assert np.all(q >= env.lower - 1e-12) and np.all(q <= env.upper + 1e-12)
        assert np.abs(q - q_now).max() <= cfg.max_joint_step_rad + 1e-12
        assert np.abs(q - q_now).max() / dt <= cfg.max_joint_velocity_rad_s + 1e-9
        assert (np.abs((q - q_now) / dt - v_prev) / dt).max() <= cfg.max_joint_acceleration_rad_s2 + 1e-6
        assert cfg.workspace.contains(fk(q)[0])
        assert np.linalg.norm(fk(q)[0] - fk(q_now)[0]) <= cfg.max_tcp_step_m + 1e-12
        # where the command went, at most slowed: the same direction, every joint by one factor
        asked = np.clip(q_now + step, env.lower, env.upper) - q_now
        assert 0.0 <= verdict.scale <= 1.0
        np.testing.assert_allclose(q - q_now, verdict.scale * asked, atol=1e-12)
        assert env.log.rate_limited == int(verdict.scale < 1.0)
    else:
        np.testing.assert_array_equal(verdict.command, q_now)
        assert verdict.cause in CAUSES and env.log.counts[verdict.cause] == 1


# ------------------------------------------------------------------ every cause, on its own violation


@SETTINGS
@given(j=st.integers(0, 5), bad=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_non_finite_command(j, bad):
    cmd = MID.copy()
    cmd[j] = bad
    v = envelope().check(MID, cmd, 0.1)
    assert (v.accepted, v.cause) == (False, "non_finite")
    np.testing.assert_array_equal(v.command, MID)


@SETTINGS
@given(j=st.integers(0, 5), side=st.sampled_from([-1, 1]), beyond=st.floats(0.001, 1.0))
def test_joint_limit_beyond_the_margin_band(j, side, beyond):
    env = envelope(max_joint_step_rad=10.0, max_joint_velocity_rad_s=1e3, max_joint_acceleration_rad_s2=1e6,
                   max_tcp_step_m=10.0, workspace=WorkspaceBox((-1e3, 1e3), (-1e3, 1e3), (-1e3, 1e3)))
    cmd = MID.copy()
    cmd[j] = (UPPER[j] + beyond) if side > 0 else (LOWER[j] - beyond)  # beyond the URDF limit itself
    v = env.check(MID, cmd, 1.0)
    assert (v.accepted, v.cause) == (False, "joint_limit")


@SETTINGS
@given(j=st.integers(0, 5), side=st.sampled_from([-1, 1]), into=st.floats(0.0, 1.0))
def test_targets_inside_the_margin_band_are_clamped_to_it(j, side, into):
    env = envelope(workspace=WorkspaceBox((-1e3, 1e3), (-1e3, 1e3), (-1e3, 1e3)), max_tcp_step_m=10.0)
    margin = env.config.joint_limit_margin_rad
    q_now = MID.copy()
    q_now[j] = env.upper[j] - 0.01 if side > 0 else env.lower[j] + 0.01  # 10 mrad inside the band's edge
    cmd = q_now.copy()
    cmd[j] = (env.upper[j] + into * margin) if side > 0 else (env.lower[j] - into * margin)  # in the band
    v = env.check(q_now, cmd, 0.1)
    assert v.accepted, v
    expected = q_now.copy()
    expected[j] = env.upper[j] if side > 0 else env.lower[j]
    np.testing.assert_allclose(v.command, expected, atol=1e-12)


@SETTINGS
@given(j=st.integers(0, 5), step=st.floats(0.151, 0.5), sign=st.sampled_from([-1, 1]))
def test_joint_step(j, step, sign):
    env = envelope(max_joint_velocity_rad_s=1e3, max_joint_acceleration_rad_s2=1e6, max_tcp_step_m=10.0,
                   workspace=WorkspaceBox((-1e3, 1e3), (-1e3, 1e3), (-1e3, 1e3)))
    cmd = MID.copy()
    cmd[j] += sign * step
    v = env.check(MID, cmd, 1.0)
    assert (v.accepted, v.cause) == (False, "joint_step")


@SETTINGS
@given(j=st.integers(0, 5), speed=st.floats(1.01, 1.49), sign=st.sampled_from([-1, 1]),
       others=st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6))
def test_a_too_fast_command_is_slowed_along_its_direction(j, speed, sign, others):
    env = envelope(max_joint_acceleration_rad_s2=1e6)
    step = np.array(others) * 0.1
    step[j] = sign * speed * 0.1  # within the 0.15 rad step, above 1 rad/s over 0.1 s; the fastest joint
    v = env.check(MID, MID + step, 0.1)
    assert v.accepted and v.cause is None, v
    assert v.scale == pytest.approx(1.0 / speed)
    np.testing.assert_allclose(v.command - MID, step / speed, atol=1e-12)  # every joint by the same factor
    assert abs(v.command[j] - MID[j]) / 0.1 == pytest.approx(1.0)  # at the limit, not below it
    assert env.log.rate_limited == 1 and sum(env.log.counts.values()) == 0


@settings(SETTINGS, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])  # assume() keeps ~1 in 3
@given(j=st.integers(0, 5), v_prev=st.floats(-1.0, 1.0), dv=st.floats(1.01, 2.0), sign=st.sampled_from([-1, 1]))
def test_a_velocity_change_above_the_acceleration_limit_is_slowed_to_it(j, v_prev, dv, sign):
    env = envelope()
    v_cmd = v_prev + sign * dv  # a change of > 10 rad/s^2 x 0.1 s
    assume(abs(v_cmd) <= 0.99)  # within the velocity limit: acceleration is the only violation
    prev = np.zeros(6)
    prev[j] = v_prev
    cmd = MID.copy()
    cmd[j] += v_cmd * 0.1
    v = env.check(MID, cmd, 0.1, v_previous=prev)
    assert v.accepted and v.scale < 1.0, v
    v_sent = (v.command[j] - MID[j]) / 0.1
    assert abs(v_sent - v_prev) / 0.1 == pytest.approx(10.0)  # the change is the limit's
    assert np.sign(v_sent - v_prev) == sign  # toward what was asked


def test_a_stop_the_acceleration_limit_cannot_make_in_one_step_is_rejected():
    env = envelope()
    prev = np.r_[0.9, 0, 0, 0, 0, 0]  # 0.9 rad/s; at 0.05 s the limit allows a change of 0.5 rad/s
    v = env.check(MID, MID + np.r_[0, 0.01, 0, 0, 0, 0], 0.05, v_previous=prev)  # joint1 would stop dead
    assert (v.accepted, v.cause) == (False, "joint_acceleration")
    np.testing.assert_array_equal(v.command, MID)
    ok = env.check(MID, MID + np.r_[0.9 * 0.05, 0, 0, 0, 0, 0], 0.05, v_previous=prev)  # keeps going: fine
    assert ok.accepted and ok.scale == 1.0


def test_acceleration_is_limited_against_the_last_accepted_command_and_a_hold_resets_it():
    env = envelope()
    cmd = MID + np.r_[0.08, 0, 0, 0, 0, 0]  # 0.8 rad/s from rest: 8 rad/s^2
    assert env.check(MID, cmd, 0.1).scale == 1.0
    back = cmd - np.r_[0.08, 0, 0, 0, 0, 0]  # -0.8 rad/s right after +0.8: 16 rad/s^2
    v = env.check(cmd, back, 0.1)
    assert v.accepted and v.scale == pytest.approx(0.25)  # -0.2 rad/s: a change of 10 rad/s^2
    env2 = envelope()
    assert env2.check(MID, cmd, 0.1).scale == 1.0
    env2.reset_motion()  # a hold elsewhere (stale inputs, ~/stop)
    assert env2.check(cmd, back, 0.1).scale == 1.0  # from rest: 8 rad/s^2


def test_a_policy_that_keeps_asking_too_fast_is_slowed_not_frozen():
    """The deadlock a rejecting envelope makes: the committed parallel head asks joint6 for 1.14 rad/s
    on corn (limit 1.0); rejected, the arm holds, and from rest the same command is asked again. Slowed,
    the arm follows at the limits and arrives."""
    env = envelope(workspace=WorkspaceBox((-1e3, 1e3), (-1e3, 1e3), (-1e3, 1e3)), max_tcp_step_m=10.0)
    goal = MID + np.r_[0, 0, 0, 0, 0, 1.0]
    q = MID.copy()
    for _ in range(30):
        v = env.check(q, q + np.clip(goal - q, -0.114, 0.114), 0.1)  # 1.14 rad/s while far
        assert v.accepted, v
        q = v.command  # the arm tracks the accepted command
    np.testing.assert_allclose(q, goal, atol=1e-9)
    assert env.log.rate_limited >= 9 and sum(env.log.counts.values()) == 0


@SETTINGS
@given(axis=st.integers(0, 2), sign=st.sampled_from([-1, 1]))
def test_workspace(axis, sign):
    box = config().workspace
    lo, hi = (box.x, box.y, box.z)[axis]
    j = TCP_JOINTS[axis]
    q_now = MID.copy()
    edge = hi - 0.002 if sign > 0 else lo + 0.002  # TCP 2 mm inside the box, then 5 mm out
    q_now[j] = MID[j] + (edge - CENTRE[axis]) / 0.1
    cmd = q_now.copy()
    cmd[j] += sign * 0.05  # 5 mm of TCP
    v = envelope().check(q_now, cmd, 0.1)
    assert (v.accepted, v.cause) == (False, "workspace")


@SETTINGS
@given(j=st.sampled_from(TCP_JOINTS), step=st.floats(0.41, 1.4))
def test_tcp_step(j, step):
    env = envelope(max_joint_step_rad=2.0, max_joint_velocity_rad_s=1e3, max_joint_acceleration_rad_s2=1e6)
    cmd = MID.copy()
    cmd[j] -= step  # 0.1 m/rad: > 40 mm, inside the box
    v = env.check(MID, cmd, 1.0)
    assert (v.accepted, v.cause) == (False, "tcp_step")


@SETTINGS
@given(step=joint_vec.map(lambda s: 0.1 * s))
def test_a_non_converged_ik_target_is_never_sent(step):
    env = envelope()
    cmd = MID + step
    assert env.check_target(MID, cmd, 0.1, converged=True).accepted == envelope().check(MID, cmd, 0.1).accepted
    v = env.check_target(MID, cmd, 0.1, converged=False)
    assert (v.accepted, v.cause) == (False, "ik_failed")
    np.testing.assert_array_equal(v.command, MID)  # the hold, never the IK's best guess


def test_every_cause_of_the_envelope_is_a_known_cause():
    for cause in ("non_finite", "joint_limit", "joint_step", "joint_acceleration", "workspace",
                  "tcp_step", "ik_failed", "driver_fault"):
        assert cause in CAUSES


def test_safety_yaml_gives_the_acceleration_and_jerk_limits():
    cfg = SafetyConfig.load()
    assert cfg.max_joint_acceleration_rad_s2 == pytest.approx(10.0)
    assert cfg.max_joint_jerk_rad_s3 == pytest.approx(100.0)
    with pytest.raises(ValueError, match="max_joint_acceleration_rad_s2"):
        config(max_joint_acceleration_rad_s2=float("nan"))
