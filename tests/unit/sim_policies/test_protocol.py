"""The bare switch protocol on the real MuJoCo SimWorld (no rendering; actors ignore images)."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.sim


class HoldStill:
    """Zero motion, gripper open: no task can succeed; records the instructions it was given."""

    def __init__(self, h=16):
        self.h = h
        self.seen: list[str] = []

    def act(self, obs, instruction):
        self.seen.append(instruction)
        return np.zeros((self.h, 7))


@pytest.fixture(scope="module")
def world():
    from sim_bridge.world import SimWorld

    return SimWorld(render=False)


def test_switch_at_step_30_replans_with_the_new_instruction(world):
    from causeway_core.eval.protocol import ProtocolConfig, instruction_of, run_switch

    actor = HoldStill()
    cfg = ProtocolConfig(execute_steps=8, horizon_after_switch=12)
    res = run_switch(world, actor, "plate", "button", "30", init_index=0, seed=0, cfg=cfg)
    assert res.switched_at == 30 and res.steps == 42 and not res.success
    ell_a, ell_b = instruction_of("plate"), instruction_of("button")
    # steps 0..29 query every 8 steps (0, 8, 16, 24) under ℓ_A; the switch re-plans at once under ℓ_B
    assert actor.seen == [ell_a] * 4 + [ell_b] * 2
    assert len(res.ee_path) == 42
    assert np.allclose(res.ee_path[0], res.ee_path[-1], atol=5e-3)  # holding still


def test_done_timing_without_completion_switches_at_the_limit(world):
    from causeway_core.eval.protocol import ProtocolConfig, run_switch

    res = run_switch(world, HoldStill(), "corn", "shelf", "done", 1, 0,
                     ProtocolConfig(a_max_steps=10, horizon_after_switch=5))
    assert res.a_completed is False and res.switched_at == 10 and res.steps == 15 and not res.success


def test_protocol_rejects_bad_input(world):
    from causeway_core.eval.protocol import ProtocolConfig, run_from_scratch, run_switch

    with pytest.raises(ValueError, match="timing"):
        run_switch(world, HoldStill(), "plate", "button", "45", 0, 0)
    with pytest.raises(ValueError, match="different"):
        run_switch(world, HoldStill(), "plate", "plate", "30", 0, 0)
    with pytest.raises(ValueError, match=r"\(H, 7\)"):
        run_from_scratch(world, HoldStill(h=0), "button", 0, 0, ProtocolConfig(horizon_from_scratch=2))
    with pytest.raises(ValueError, match="horizon_from_scratch"):
        ProtocolConfig(horizon_from_scratch=0)
