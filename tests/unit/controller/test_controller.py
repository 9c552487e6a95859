"""The one controller (causeway_core.controller): instruction matching, engagement, bare vs
written chunks, IK of one action. On an UNTRAINED development bundle: mechanics, not behaviour."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = [pytest.mark.models, pytest.mark.sim]


@pytest.fixture(scope="module")
def bundle_path(tmp_path_factory):
    from causeway_core.eval.demos import make_dev_bundle

    return make_dev_bundle(tmp_path_factory.mktemp("ctl") / "dev-parallel", head="parallel", init_indices=range(3))


def make_controller(bundle_path, method="causeway"):
    from causeway_core.bundle import load_bundle
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.controller import CausewayController, ControllerConfig
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.tasks import load_task_library

    library, basin = load_task_library(), load_basin_config()
    b = load_bundle(bundle_path, library, basin)
    return CausewayController(b.policy, XArm6Kinematics(), library, b.reentry, b.gains,
                              load_schedule_config(), basin, ControllerConfig(method=method))


@pytest.fixture(scope="module")
def world():
    from sim_bridge.world import SimWorld

    w = SimWorld(render=True)
    yield w
    w.close()


def observation(world, task="plate", init_index=0):
    from causeway_core.eval.rollout import robot_observation

    return robot_observation(world.reset(task, init_index, seed=0, render=True))


def test_unknown_instruction_runs_bare_and_plan_is_the_policy_chunk(bundle_path, world):
    import torch

    ctl = make_controller(bundle_path)
    update = ctl.instruct("dance the tango")
    assert update.task is None and not update.engaged
    obs = observation(world)
    assert ctl.observe(obs) is None
    plan = ctl.plan(obs)
    assert plan.mode == "bare" and plan.gains == {} and plan.chunk.shape == (16, 7)
    from causeway_core.observation import policy_inputs

    with torch.no_grad():
        direct = ctl.policy.decode(policy_inputs(obs), "dance the tango")[0].numpy()
    np.testing.assert_array_equal(plan.chunk, direct.astype(float))  # parallel head: deterministic


def hand_at(world, ctl, p, task="plate"):
    """Observation with the TCP moved (IK, pointing down as at home) to ``p``."""
    from causeway_core.eval.rollout import robot_observation

    obs = observation(world, task)
    _, R = ctl.kinematics.fk(obs.joint_positions)
    ik = ctl.kinematics.ik(np.asarray(p, float), R, obs.joint_positions)
    assert ik.converged
    world.set_joint_state(ik.q, 0.0)
    return robot_observation(world.observe(render=True))


def test_switch_outside_the_basin_engages_the_write(bundle_path, world):
    ctl = make_controller(bundle_path)
    # The home pose starts every demonstration, so it lies in every task's basin (F(s) = all
    # tasks there, as in the paper); above the plate it lies in none of the button's.
    obs = hand_at(world, ctl, [0.27, 0.30, 0.15])
    update = ctl.instruct("press the button")
    assert update.task.name == "button" and update.engaged
    inside, failing = ctl.in_entry_basin(obs)
    assert not inside and "position" in failing
    step = ctl.observe(obs)
    assert step.phase.name == "PREPOINT" and step.write_active
    plan = ctl.plan(obs)
    assert plan.mode == "causeway" and plan.write_norm > 0 and set(plan.gains) >= {"position", "approach"}
    bare = make_controller(bundle_path, method="bare")
    bare.instruct("press the button")
    assert bare.observe(obs) is None
    bare_plan = bare.plan(obs)
    assert bare_plan.mode == "bare"
    assert not np.allclose(plan.chunk, bare_plan.chunk), "the write did not change the decoded chunk"


def test_switch_inside_the_basin_stays_bare(bundle_path, world):
    from causeway_core.state import OPEN_PHASE

    ctl = make_controller(bundle_path)
    ctl.instruct("press the button")
    obs = observation(world, "button")
    entry = ctl.reentry["button"]
    s = entry.basin.sets[OPEN_PHASE]
    opens = [i for i, g in enumerate(s.gripper_labels) if g == "open"]
    k = opens[len(opens) // 2]  # a demonstrated approach state with the gripper open, like now
    p_target = obs.object_positions[s.reference] + s.relative_position[k]
    ik = ctl.kinematics.ik(p_target, s.rotation[k], obs.joint_positions)
    assert ik.converged
    world.set_joint_state(ik.q, 0.0)
    from causeway_core.eval.rollout import robot_observation

    obs_in = robot_observation(world.observe(render=True))
    assert ctl.in_entry_basin(obs_in)[0]
    step = ctl.observe(obs_in)
    assert step.phase.name == "BARE" and not step.write_active
    assert ctl.plan(obs_in).mode == "bare"


def test_joint_target_applies_the_action_in_the_world_frame(bundle_path, world):
    from causeway_core.geometry import so3_exp, so3_log

    ctl = make_controller(bundle_path)
    obs = observation(world)
    p, R = ctl.kinematics.fk(obs.joint_positions)
    action = np.array([0.01, -0.02, 0.015, 0.0, 0.0, 0.05, 0.7])
    q, closure, converged = ctl.joint_target(obs.joint_positions, action)
    assert converged and closure == pytest.approx(0.7)
    p2, R2 = ctl.kinematics.fk(q)
    np.testing.assert_allclose(p2, p + action[:3], atol=5e-4)
    np.testing.assert_allclose(so3_log(R2 @ R.T), action[3:6], atol=5e-3)  # R+ = Exp(dr) R
    with pytest.raises(ValueError):
        ctl.joint_target(obs.joint_positions, [np.nan] * 7)


def test_the_bundle_sets_the_replanning_period_and_an_override_must_fit_a_chunk(bundle_path, tmp_path):
    """config.json's n_action_steps (LeRobot's field) is the controller's period; 0/None keeps it."""
    import json
    import shutil

    from causeway_core.bundle import bundle_n_action_steps, load_bundle, resolve_n_action_steps
    from causeway_core.config import load_basin_config
    from causeway_core.tasks import load_task_library

    library, basin = load_task_library(), load_basin_config()
    b = load_bundle(bundle_path, library, basin)
    assert (b.n_action_steps, b.policy.chunk_length) == (8, 16)  # make_dev_bundle's config
    assert resolve_n_action_steps(None, b) == resolve_n_action_steps(0, b) == 8
    assert resolve_n_action_steps(16, b) == 16
    for bad in (17, -1, 2.5, True):
        with pytest.raises(ValueError, match=r"n_action_steps must be 0 \(the bundle's, 8\)"):
            resolve_n_action_steps(bad, b)

    copy = shutil.copytree(bundle_path, tmp_path / "copy")
    cfg = json.loads((copy / "config.json").read_text())
    for value, expected in ((3, 3), (None, 16)):  # None: the field absent → whole chunks
        if value is None:
            cfg.pop("n_action_steps")
        else:
            cfg["n_action_steps"] = value
        (copy / "config.json").write_text(json.dumps(cfg))
        assert bundle_n_action_steps(copy, 16) == expected
    cfg["n_action_steps"] = 0
    (copy / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=r"config.json: n_action_steps must be an integer in \[1, chunk length 16\], got 0"):
        bundle_n_action_steps(copy, 16)
