"""Representation write through LeRobot's real ACTPolicy (parallel head, K = 1; Sec. IV-A)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causeway_core.policies.lerobot_act import ACTFrozenPolicy
from causeway_core.write.engine import WriteEngine
from causeway_core.write.objectives import channel_objectives

pytestmark = pytest.mark.models

U_P = np.array([0.0, 0.6, 0.8])
DIRS = {"position": U_P, "approach": np.array([1.0, 0.0, 0.0]), "roll": np.array([0.0, 0.0, -1.0])}


def test_bare_zero_delta_bit_for_bit_and_one_call_per_layer(tiny_act, make_act_obs, make_unnormalizer):
    adapter = ACTFrozenPolicy(tiny_act, layers=(0, 1), unnormalizer=make_unnormalizer())
    obs = make_act_obs(0)
    reference = tiny_act.predict_action_chunk(obs)
    assert torch.equal(ACTFrozenPolicy(tiny_act).decode(obs, None, delta=torch.zeros(32)),
                       ACTFrozenPolicy(tiny_act).decode(obs, None))
    assert torch.equal(ACTFrozenPolicy(tiny_act).decode(obs, None, delta=torch.zeros(32)), reference)
    ctx = adapter.prepare(obs, None)
    _, _, _, _, calls = WriteEngine(adapter).channel_gradients(ctx, ("position",), DIRS)
    assert calls == [1, 1]  # K = 1: one forward pass per site layer


def test_gradient_matches_finite_difference_and_moves_along_u_p(tiny_act, make_act_obs, make_unnormalizer):
    adapter = ACTFrozenPolicy(tiny_act, unnormalizer=make_unnormalizer())
    engine = WriteEngine(adapter)
    ctx = adapter.prepare(make_act_obs(1), None)
    units, _, norms, bare, _ = engine.channel_gradients(ctx, ("position", "approach", "roll", "gripper"), DIRS)
    grad = units["position"] * norms["position"]
    v = torch.randn(adapter.hidden_dim, generator=torch.Generator().manual_seed(3))
    v = v / v.norm()
    eps = 1e-2
    j = lambda s: float(channel_objectives(engine.decode_with_delta(ctx, s * eps * v), ("position",), DIRS)[0])  # noqa: E731
    assert (j(1.0) - j(-1.0)) / (2 * eps) == pytest.approx(float(grad @ v), rel=2e-2)
    shifted = engine.decode_with_delta(ctx, 0.05 * units["position"])
    assert float((shifted - bare)[0, :, 0:3].sum(dim=0).numpy() @ U_P) > 0.0


def test_weights_untouched_and_bad_layer(tiny_act, make_act_obs):
    before = {k: v.clone() for k, v in tiny_act.state_dict().items()}
    WriteEngine(ACTFrozenPolicy(tiny_act)).step(make_act_obs(2), None, DIRS, {"position": 1.0, "roll": 0.3})
    assert all(torch.equal(before[k], v) for k, v in tiny_act.state_dict().items())
    assert all(p.grad is None for p in tiny_act.parameters())
    with pytest.raises(ValueError, match="decoder layer 5"):
        ACTFrozenPolicy(tiny_act, layers=(5,))
    with pytest.raises(ValueError, match="observation.state"):
        ACTFrozenPolicy(tiny_act).decode({"observation.images.front": torch.rand(1, 3, 32, 32),
                                          "observation.state": torch.zeros(1, 3)}, None)
