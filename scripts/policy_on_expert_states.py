"""The policy's decoded chunk on the scripted expert's own states (issue 6 diagnosis).

Runs the expert of TASK from initial state K (seed 0) and, at the listed steps, decodes one chunk
with the bundle's policy from the expert's observation (bare controller, the harness's loader),
printing the expert's closure command beside the policy's first 8. It tells a policy that has
not learned an action on the demonstrated states from one that leaves them (covariate shift).

    python scripts/policy_on_expert_states.py checkpoints/sim/flow shelf 0
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("bundle")
    p.add_argument("task")
    p.add_argument("init_index", type=int)
    p.add_argument("--steps", default="44,46,48,50,52,54,56,60,66,72,80")
    a = p.parse_args()

    from causeway_core.eval.config import load_eval_config
    from causeway_core.eval.context import ContextSpec, build_context
    from causeway_core.eval.methods import build_controller
    from causeway_core.eval.rollout import robot_observation, seed_everything
    from sim_bridge.expert import ScriptedExpert

    ctx = build_context(ContextSpec(bundle=a.bundle, label="policy", config=load_eval_config()))
    world = ctx.world
    seed_everything(0)
    world.reset(a.task, a.init_index, 0, render=False)
    controller, _ = build_controller(ctx, "bare")
    controller.instruct(ctx.library[a.task].instruction)
    expert = ScriptedExpert()
    expert.reset(a.task)
    steps = {int(s) for s in a.steps.split(",")}
    for step in range(max(steps) + 1):
        action = expert.act(world)
        if step in steps:
            obs = robot_observation(world.observe(render=True))
            controller.observe(obs)
            chunk = controller.plan(obs).chunk
            print(f"step {step:3d} {expert.phase:8s} expert g={action[6]:.0f} closure={world.gripper_closure():.3f} "
                  f"held={world.held_object()} policy g[:8]={np.round(chunk[:8, 6], 2).tolist()}")
        world.step(action)


if __name__ == "__main__":
    main()
