"""The harness's one rollout loop (causeway_core.eval.rollout) on the real MuJoCo SimWorld.

The controller, kinematics, schedule and re-entry data are the real ones; the frozen policy is a
stand-in (the controller only calls ``decode``): ``StillPolicy`` never moves, ``ExpertPolicy``
plays the scripted expert of the task its instruction names (privileged: it reads the world).
Cameras render at 16 px (nothing reads the images).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytestmark = pytest.mark.sim


class StillPolicy:
    """Zero motion, gripper open, chunks of H = 16; records the instruction of every decode."""

    def __init__(self):
        self.seen: list[str] = []

    def decode(self, obs, instruction, delta=None):
        import torch

        self.seen.append(instruction)
        return torch.zeros(16, 7)


class ExpertPolicy:
    """One scripted-expert action per decode, for the task of the instruction (``fixed_task``:
    that task's expert whatever the instruction, never reset)."""

    def __init__(self, world, library, fixed_task: str | None = None):
        from sim_bridge.expert import ScriptedExpert

        self.world, self.fixed = world, fixed_task
        self.task_of = {t.instruction: name for name, t in library.items()}
        self.expert, self.task = ScriptedExpert(), None
        self.seen: list[str] = []

    def decode(self, obs, instruction, delta=None):
        import torch

        self.seen.append(instruction)
        task = self.fixed or self.task_of[instruction]
        if task != self.task:
            self.expert.reset(task)
            self.task = task
        return torch.tensor(np.asarray(self.expert.act(self.world), dtype=np.float32)[None])


@pytest.fixture(scope="module")
def base_ctx():
    from causeway_core.config import load_basin_config, load_gain_profile, load_schedule_config
    from causeway_core.eval.config import load_eval_config
    from causeway_core.eval.context import ContextSpec, EvalContext
    from causeway_core.eval.demos import expert_rollouts
    from causeway_core.reentry import ReentryLibrary
    from causeway_core.tasks import load_task_library
    from sim_bridge.world import SimWorld

    library, basin, schedule = load_task_library(), load_basin_config(), load_schedule_config()
    world = SimWorld(render=True)
    world.cameras = {n: dataclasses.replace(c, width=16, height=16) for n, c in world.cameras.items()}
    demos = [r.demo for r in expert_rollouts(world, list(library), [0], [100])]
    one_demo = dataclasses.replace(schedule, target_rule=dataclasses.replace(schedule.target_rule, min_demonstrations=1))
    reentry = ReentryLibrary.from_demonstrations(demos, library, basin, one_demo)  # one demo per task
    return EvalContext(spec=ContextSpec("(none)", "test", load_eval_config()), world=world, kinematics=world.kin,
                       library=library, policy=None, reentry=reentry, gains=load_gain_profile("flow"),
                       gain_profile="flow", n_action_steps=8, schedule_config=schedule, basin_config=basin,
                       dev_untrained=True)


def _ctx(base, policy, **protocol):
    from causeway_core.eval.config import with_overrides

    spec = dataclasses.replace(base.spec, config=with_overrides(base.spec.config, **protocol))
    return dataclasses.replace(base, spec=spec, policy=policy)


def test_switch_at_step_30_replans_at_once_with_the_new_instruction(base_ctx):
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec

    policy = StillPolicy()
    ctx = _ctx(base_ctx, policy, target_horizon=12)
    res = run_trial(TrialSpec("switch", "test", "bare", "plate", "button", "30", 0, 0), ctx)
    assert res["switch_step"] == 30 and res["steps_after_switch"] == 12 and not res["success"]
    assert not res["source_completed"] and not res["reached"]
    ell_a, ell_b = ctx.library["plate"].instruction, ctx.library["button"].instruction
    # ℓ_A decodes at steps 0, 8, 16, 24 (8 of every 16-action chunk run); at step 30 the current
    # chunk is dropped and ℓ_B decodes at once (30), then at 38
    assert policy.seen == [ell_a] * 4 + [ell_b] * 2
    assert res["torch_threads"] >= 1 and res["wall_s"] > 0


def test_scratch_trial_runs_the_target_instruction_until_success(base_ctx):
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec

    spec = TrialSpec("scratch", "test", "bare", None, "button", "scratch", 0, 0)
    policy = ExpertPolicy(base_ctx.world, base_ctx.library)
    res = run_trial(spec, _ctx(base_ctx, policy, target_horizon=200))
    assert res["success"] and res["reached"] and 10 < res["steps"] < 200
    assert set(policy.seen) == {base_ctx.library["button"].instruction}
    assert len(policy.seen) == res["steps"]  # one-action chunks: a decode every step

    still = run_trial(spec, _ctx(base_ctx, StillPolicy(), target_horizon=20))
    assert not still["success"] and still["steps"] == 20


def test_scratch_trial_says_how_the_grasp_went(base_ctx):
    """The expert's pick of the bowl: the pads close 7-11 mm below the bowl's centre, it carries
    the bowl up to the carry height with the gripper commanded shut; a still hand grasps nothing."""
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec
    from sim_bridge.expert import ExpertConfig

    spec = TrialSpec("scratch", "test", "bare", None, "plate", "scratch", 0, 0)
    res = run_trial(spec, _ctx(base_ctx, ExpertPolicy(base_ctx.world, base_ctx.library), target_horizon=250))
    assert res["success"], res
    assert 30 < res["grasp_step"] < res["steps"] and res["held_steps"] > 30
    assert res["grasp_tcp_height_m"] == pytest.approx(ExpertConfig.bowl_grasp_dz, abs=0.006)  # its goal, within reach_tol
    assert res["lift_m"] > 0.1 and res["closure_command_held"] > 0.95

    still = run_trial(spec, _ctx(base_ctx, StillPolicy(), target_horizon=20))
    assert still["grasp_step"] is None and still["held_steps"] == 0 and still["closure_command_held"] is None
    button = run_trial(TrialSpec("scratch", "test", "bare", None, "button", "scratch", 0, 0),
                       _ctx(base_ctx, ExpertPolicy(base_ctx.world, base_ctx.library), target_horizon=200))
    assert button["grasp_step"] is None and button["lift_m"] == 0.0


def test_done_timing_switches_when_a_completes_or_at_the_source_horizon(base_ctx):
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec

    expert = ExpertPolicy(base_ctx.world, base_ctx.library)
    done = run_trial(TrialSpec("switch", "test", "bare", "button", "corn", "done", 0, 0),
                     _ctx(base_ctx, expert, source_horizon=200, target_horizon=3))
    assert done["source_completed"] and 10 < done["switch_step"] < 200
    assert expert.seen[done["switch_step"]] == base_ctx.library["corn"].instruction

    never = run_trial(TrialSpec("switch", "test", "bare", "corn", "shelf", "done", 1, 0),
                      _ctx(base_ctx, StillPolicy(), source_horizon=70, target_horizon=5))
    assert not never["source_completed"] and never["switch_step"] == 70 and never["steps_after_switch"] == 5


def test_a_button_press_before_the_switch_is_not_success_of_b(base_ctx):
    """The button predicate latches; a press under ℓ_A must not count for B = button."""
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec

    def presser_ctx():
        presser = ExpertPolicy(base_ctx.world, base_ctx.library, fixed_task="button")
        return _ctx(base_ctx, presser, source_horizon=200, target_horizon=5)

    # the pressing expert, as task A = button, presses within the step count this gives
    a_phase = run_trial(TrialSpec("switch", "test", "bare", "button", "plate", "done", 0, 0), presser_ctx())
    assert a_phase["source_completed"] and a_phase["switch_step"] < 55
    # the same presses happen under ℓ_plate before a switch at step 60; then it holds still
    res = run_trial(TrialSpec("switch", "test", "bare", "plate", "button", "60", 0, 0), presser_ctx())
    assert not res["success"] and res["steps_after_switch"] == 5


def test_trial_specs_reject_bad_input():
    from causeway_core.config import ConfigError
    from causeway_core.eval.config import ProtocolConfig
    from causeway_core.eval.trials import TrialSpec

    with pytest.raises(ValueError, match="timing"):
        TrialSpec("switch", "p", "bare", "plate", "button", "45", 0, 0)
    with pytest.raises(ValueError, match="different"):
        TrialSpec("switch", "p", "bare", "plate", "plate", "30", 0, 0)
    with pytest.raises(ValueError, match="scratch trial"):
        TrialSpec("scratch", "p", "causeway", None, "plate", "scratch", 0, 0)
    with pytest.raises(ValueError, match="scratch trial"):
        TrialSpec("scratch", "p", "bare", "button", "plate", "scratch", 0, 0)
    with pytest.raises(ConfigError, match="target_horizon"):
        ProtocolConfig(target_horizon=0)


def test_phase_trace_lists_each_change_of_phase_with_its_first_step():
    from causeway_core.eval.rollout import phase_trace

    phases = ["release", "release", "prepoint", "release", "prepoint", "prepoint", "approach"]
    assert phase_trace(phases) == [[0, "release"], [2, "prepoint"], [3, "release"], [4, "prepoint"], [6, "approach"]]
    assert phase_trace([]) == []


def test_switch_trials_record_the_state_they_hand_to_the_policy(base_ctx):
    """Placement into the button hands over at T* in T*'s own gripper state (the button demos
    travel closed), at rest, with the whole horizon left; a bare switch that never hands off
    records the end state; every component of eval.handoff is there."""
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec

    ctx = _ctx(base_ctx, StillPolicy(), target_horizon=6)
    t_star = ctx.reentry["button"].targets["open"]
    assert t_star.gripper_label == "closed_empty" and t_star.gripper_closure == 1.0
    placed = run_trial(TrialSpec("switch", "test", "placement", "plate", "button", "30", 0, 0), ctx)["handoff_state"]
    assert placed["at"] == "handoff" and placed["step"] == 0 and placed["steps_left"] == 6
    assert placed["position_error_mm"] < 1.0 and placed["approach_error_deg"] < 0.5 and abs(placed["roll_rad"]) < 0.01
    assert placed["gripper_closure"] == pytest.approx(t_star.gripper_closure, abs=0.05)
    assert placed["tcp_speed_mps"] == 0.0 and placed["max_joint_speed_radps"] == 0.0
    assert placed["state_z"] is None and placed["max_abs_state_z"] is None  # no normaliser in this context
    assert set(placed["object_displacement_m"]) == set(ctx.world.object_poses())
    end = run_trial(TrialSpec("switch", "test", "bare", "plate", "button", "30", 0, 0), ctx)["handoff_state"]
    assert end["at"] == "end" and end["step"] == 6 and end["steps_left"] == 0
    assert end["position_error_mm"] > 30.0  # the still arm never got near T*


class LeapPolicy:
    """Asks the hand to dive 0.3 m in one step (the envelope allows 0.04 m of TCP per command) and
    the gripper to close."""

    def decode(self, obs, instruction, delta=None):
        import torch

        return torch.tensor([[0.0, 0.0, -0.3, 0.0, 0.0, 0.0, 1.0]] * 16)


class SpinPolicy:
    """Asks joint 6 alone (a rotation about the tool axis) for ``rate`` rad/s, gripper open."""

    def __init__(self, rate: float, dt: float):
        self.step = rate * dt

    def decode(self, obs, instruction, delta=None):
        import torch

        return torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, self.step, 0.0]] * 16)


def test_the_envelope_holds_what_it_rejects_and_slows_what_is_too_fast(base_ctx):
    """The harness's commands pass safety.yaml's envelope as the node's do. A 0.3 m dive per step
    is held at the measured joints every step (the hand stays, the gripper is not commanded) and
    counted by cause; a spin asked at 1.3 rad/s (limit 1.0) is sent at the limit, not frozen; the
    demonstrated motion passes untouched."""
    from causeway_core.eval.rollout import run_trial
    from causeway_core.eval.trials import TrialSpec
    from causeway_core.safety import SafetyConfig

    world = base_ctx.world
    world.reset("button", 0, 0, render=False)
    p_start = world.ee_pose()[0]
    res = run_trial(TrialSpec("scratch", "test", "bare", None, "button", "scratch", 0, 0),
                    _ctx(base_ctx, LeapPolicy(), target_horizon=20))
    assert not res["success"] and res["steps"] == 20
    assert sum(res["envelope_holds"].values()) == 20, res["envelope_holds"]
    assert set(res["envelope_holds"]) <= {"joint_step", "tcp_step", "workspace", "ik_failed"}
    assert np.linalg.norm(world.ee_pose()[0] - p_start) < 0.002
    assert world.gripper_closure() < 0.05

    v_max = SafetyConfig.load().max_joint_velocity_rad_s
    q0 = world.arm_q()
    spin = run_trial(TrialSpec("scratch", "test", "bare", None, "button", "scratch", 0, 0),
                     _ctx(base_ctx, SpinPolicy(1.3 * v_max, world.dt), target_horizon=10))
    assert spin["envelope_holds"] == {} and spin["rate_limited"] >= 9, spin
    turned = abs(world.arm_q()[5] - q0[5])
    # moving (the servo tracks a step behind the measured joints the limit is applied to), never past the limit
    assert 0.6 * 10 * v_max * world.dt < turned <= 10 * v_max * world.dt + 1e-6

    expert = run_trial(TrialSpec("scratch", "test", "bare", None, "plate", "scratch", 0, 0),
                       _ctx(base_ctx, ExpertPolicy(world, base_ctx.library), target_horizon=250))
    assert expert["success"] and expert["envelope_holds"] == {} and expert["rate_limited"] == 0, expert
