"""The safety envelope (safety.yaml) must admit what the demonstrations do: the scripted expert's
motion over the 8 initial states of every task, fed step by step to ``SafetyEnvelope.check`` as
the commands that reproduce it (each step's next measured joints), is accepted every time — the
workspace floor once sat at 15 mm, above the bowl's (12 mm) and the cob's (4.6 mm) grasps, so the
policy node would have held every grasp of those tasks."""

from __future__ import annotations

import os

import numpy as np
import pytest

pytestmark = pytest.mark.sim

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.mark.parametrize("task", ["button", "plate", "shelf", "corn"])
def test_the_experts_motion_passes_the_envelope(task):
    from causeway_core.safety import RejectionLog, SafetyConfig, SafetyEnvelope
    from sim_bridge.expert import ScriptedExpert
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    try:
        kin = world.kin
        refused = []
        for k in range(8):
            log = RejectionLog()
            envelope = SafetyEnvelope(SafetyConfig.load(), kin.lower, kin.upper, kin.fk, log)
            world.reset(task, k, 0)
            expert = ScriptedExpert()
            expert.reset(task)
            q = world.arm_q()
            for step in range(400):
                world.step(expert.act(world))
                q_next = world.arm_q()
                verdict = envelope.check(q, q_next, world.dt)
                if not verdict.accepted:
                    refused.append((k, step, verdict.cause, verdict.detail))
                q = q_next
                if expert.phase == "DONE":
                    break
            assert expert.phase == "DONE", (task, k)
        assert not refused, refused[:5]
    finally:
        world.close()
