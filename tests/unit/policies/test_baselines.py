"""Steering baselines (Sec. V-A) on the real tiny π0.5 / ACT policies."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causeway_core import baselines
from causeway_core.policies.lerobot_act import ACTFrozenPolicy
from causeway_core.policies.lerobot_pi05 import PI05FrozenPolicy

pytestmark = pytest.mark.models


def _obs_pair(make_pi05_obs):
    obs_b = make_pi05_obs(20)
    obs_a = dict(obs_b)
    obs_a["observation.language.tokens"] = make_pi05_obs(21)["observation.language.tokens"]
    return obs_a, obs_b


def test_cpg_weight_one_is_the_bare_b_decode_and_weight_two_differs(tiny_pi05, make_pi05_obs):
    adapter = PI05FrozenPolicy(tiny_pi05, layers=(2,))
    obs_a, obs_b = _obs_pair(make_pi05_obs)
    torch.manual_seed(0)
    bare_b = baselines.bare_switch(adapter, obs_b, None)
    torch.manual_seed(0)
    cpg1 = baselines.cpg_decode(adapter, obs_b, None, None, baselines.CPGConfig(weight=1.0), obs_a=obs_a)
    torch.testing.assert_close(cpg1, bare_b, rtol=1e-5, atol=1e-6)
    torch.manual_seed(0)
    cpg2 = baselines.cpg_decode(adapter, obs_b, None, None, baselines.CPGConfig(weight=2.0), obs_a=obs_a)
    assert not torch.allclose(cpg2, bare_b)


def test_cpg_on_parallel_head_is_chunk_extrapolation(tiny_act, make_act_obs):
    adapter = ACTFrozenPolicy(tiny_act)
    obs_a, obs_b = make_act_obs(1), make_act_obs(2)
    a, b = adapter.decode(obs_a, None), adapter.decode(obs_b, None)
    out = baselines.cpg_decode(adapter, obs_b, None, None, baselines.CPGConfig(weight=3.0), obs_a=obs_a)
    torch.testing.assert_close(out, a + 3.0 * (b - a), rtol=1e-5, atol=1e-6)


def test_caa_direction_is_unit_and_changes_the_chunk(tiny_pi05, make_pi05_obs):
    adapter = PI05FrozenPolicy(tiny_pi05, layers=(2,))
    obs_a, obs_b = _obs_pair(make_pi05_obs)
    torch.manual_seed(1)
    ctx_b = adapter.prepare(obs_b, None)
    ctx_a = adapter.prepare(obs_a, None)
    ctx_a.noise = ctx_b.noise
    d = baselines.caa_direction(adapter, ctx_a, ctx_b)
    assert d.shape == (adapter.hidden_dim,) and float(d.norm()) == pytest.approx(1.0, rel=1e-5)
    torch.manual_seed(1)
    bare_b = adapter.decode(obs_b, None)
    torch.manual_seed(1)
    caa = baselines.caa_decode(adapter, obs_b, None, None, baselines.CAAConfig(gain=2.0), obs_a=obs_a)
    assert not torch.allclose(caa, bare_b)
    same = dict(obs_b)
    with pytest.raises(FloatingPointError, match="zero"):
        baselines.caa_decode(adapter, obs_b, None, None, obs_a=same)


def test_action_residual_adds_the_scheduled_cartesian_signal():
    chunk = torch.zeros(1, 5, 7)
    chunk[..., 6] = 0.5
    dirs = {"position": np.array([1.0, 0.0, 0.0]), "approach": np.array([0.0, 1.0, 0.0]), "roll": np.array([0.0, 0.0, 1.0])}
    res = baselines.ActionResidualGains(position=0.01, approach=0.02, roll=0.03, gripper=0.1)
    out = baselines.action_residual(chunk, dirs, {"position": 2.0, "approach": 1.0}, res)
    torch.testing.assert_close(out[0, :, 0:3], torch.tensor([0.01, 0.0, 0.0]).expand(5, 3))
    torch.testing.assert_close(out[0, :, 3:6], torch.tensor([0.0, 0.01, 0.0]).expand(5, 3))
    opened = baselines.action_residual(chunk, dirs, {"gripper": 1.0}, res)
    torch.testing.assert_close(opened[..., 6], torch.full((1, 5), 0.4))
    with pytest.raises(ValueError, match="chunk"):
        baselines.action_residual(torch.zeros(5, 7), dirs, {"position": 1.0})
