"""Representation write through LeRobot's real PI05Policy (tiny widths, random weights, CPU).

Paper Sec. IV-A: δ broadcast to all action tokens at every decoding step (Eq. 6), gradients
through the complete K-step decode (Eq. 7), unit channel directions (Eq. 11), final decode from
the shifted representation (Eq. 16).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causeway_core.policies.lerobot_pi05 import PI05FrozenPolicy
from causeway_core.write.engine import WriteEngine, WriteEngineConfig
from causeway_core.write.objectives import channel_objectives

pytestmark = pytest.mark.models

LAYER = 2  # of the tiny expert's 4 (the paper's 15 of 18 on the real model)
U_P = np.array([0.6, -0.8, 0.0])
DIRS = {"position": U_P, "approach": np.array([0.0, 0.0, 1.0]), "roll": np.array([1.0, 0.0, 0.0])}


def _adapter(policy, make_unnormalizer, layers=(LAYER,)):
    return PI05FrozenPolicy(policy, layers=layers, unnormalizer=make_unnormalizer())


def test_bare_decode_with_zero_delta_equals_unhooked_policy_bit_for_bit(tiny_pi05, make_pi05_obs):
    obs = make_pi05_obs(1)
    adapter = PI05FrozenPolicy(tiny_pi05, layers=(LAYER,))
    torch.manual_seed(7)
    reference = tiny_pi05.predict_action_chunk(obs)
    torch.manual_seed(7)
    hooked = adapter.decode(obs, None, delta=torch.zeros(adapter.hidden_dim))
    assert torch.equal(reference, hooked)


def test_delta_reaches_action_tokens_at_every_step_and_changes_the_chunk(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer, layers=(1, LAYER))
    engine = WriteEngine(adapter)
    torch.manual_seed(0)
    ctx = adapter.prepare(make_pi05_obs(2), None)
    _, _, _, bare, calls = engine.channel_gradients(ctx, ("position",), DIRS)
    assert calls == [adapter.num_decoding_steps] * 2  # K calls per site layer
    shifted = engine.decode_with_delta(ctx, torch.full((adapter.hidden_dim,), 0.5))
    assert not torch.allclose(shifted, bare)


def test_gradient_nonzero_and_matches_finite_difference(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer)
    engine = WriteEngine(adapter)
    torch.manual_seed(1)
    ctx = adapter.prepare(make_pi05_obs(3), None)
    units, _, norms, _, _ = engine.channel_gradients(ctx, ("position", "approach", "roll", "gripper"), DIRS)
    grad_p = units["position"] * norms["position"]
    assert norms["position"] > 0
    v = torch.randn(adapter.hidden_dim, generator=torch.Generator().manual_seed(5))
    v = v / v.norm()
    eps = 1e-2

    def j_p(scale):
        chunk = engine.decode_with_delta(ctx, scale * eps * v)
        return float(channel_objectives(chunk, ("position",), DIRS)[0])

    fd = (j_p(1.0) - j_p(-1.0)) / (2 * eps)
    analytic = float(grad_p @ v)
    assert fd == pytest.approx(analytic, rel=2e-2, abs=1e-6 * norms["position"])


def test_batched_and_per_channel_vjps_agree(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer)
    torch.manual_seed(2)
    ctx = adapter.prepare(make_pi05_obs(4), None)
    chans = ("position", "approach", "roll")
    batched = WriteEngine(adapter, WriteEngineConfig(vjp="batched")).channel_gradients(ctx, chans, DIRS)[0]
    looped = WriteEngine(adapter, WriteEngineConfig(vjp="per_channel")).channel_gradients(ctx, chans, DIRS)[0]
    for c in chans:
        torch.testing.assert_close(batched[c], looped[c], rtol=1e-4, atol=1e-6)


def test_position_channel_moves_decoded_translation_along_u_p(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer)
    engine = WriteEngine(adapter)
    torch.manual_seed(3)
    obs = make_pi05_obs(5)
    result = engine.step(obs, None, DIRS, {"position": 0.05})
    moved = (result.chunk - result.bare_chunk)[0, :, 0:3].sum(dim=0).numpy()
    assert float(moved @ U_P) > 0.0
    assert result.layer_calls == [adapter.num_decoding_steps]


def test_weights_untouched_and_flags_restored(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer)
    before = {k: v.clone() for k, v in tiny_pi05.state_dict().items()}
    flags = {n: p.requires_grad for n, p in tiny_pi05.named_parameters()}
    torch.manual_seed(4)
    WriteEngine(adapter).step(make_pi05_obs(6), None, DIRS, {"position": 1.0, "approach": 0.5, "roll": 0.2})
    after = tiny_pi05.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert {n: p.requires_grad for n, p in tiny_pi05.named_parameters()} == flags
    assert all(p.grad is None for p in tiny_pi05.parameters())


def test_hooks_removed_and_flags_restored_when_decoding_raises(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer)
    site_layer = adapter.site_modules()[0]
    flags = {n: p.requires_grad for n, p in tiny_pi05.named_parameters()}

    def explode(*_):
        raise RuntimeError("boom mid-decode")

    handle = tiny_pi05.model.action_out_proj.register_forward_hook(explode)
    try:
        with pytest.raises(RuntimeError, match="boom mid-decode"):
            WriteEngine(adapter).step(make_pi05_obs(7), None, DIRS, {"position": 1.0})
    finally:
        handle.remove()
    assert len(site_layer._forward_hooks) == 0
    assert {n: p.requires_grad for n, p in tiny_pi05.named_parameters()} == flags


def test_bad_inputs_get_clear_errors(tiny_pi05, make_pi05_obs, make_unnormalizer):
    adapter = _adapter(tiny_pi05, make_unnormalizer)
    with pytest.raises(ValueError, match="empty"):
        adapter.decode({}, "press the button")
    bad = make_pi05_obs(8)
    bad["observation.images.front"] = torch.rand(1, 3, 16, 16)
    with pytest.raises(ValueError, match="observation.images.front"):
        adapter.decode(bad, None)
    with pytest.raises(ValueError, match="longer than the tokenizer limit"):
        adapter.decode(make_pi05_obs(9, n_tokens=40), None)
    no_tokens = {k: v for k, v in make_pi05_obs(10).items() if "language" not in k}
    with pytest.raises(ValueError, match="no tokenizer"):
        adapter.decode(no_tokens, "press the button")
    with pytest.raises(ValueError, match="layer 99"):
        PI05FrozenPolicy(tiny_pi05, layers=(99,))
    nan_obs = make_pi05_obs(11)
    nan_obs["observation.images.wrist"][0, 0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        adapter.decode(nan_obs, None)
    with pytest.raises(ValueError, match="zero or non-finite"):
        WriteEngine(adapter).step(make_pi05_obs(12), None, {**DIRS, "approach": np.zeros(3)}, {"approach": 1.0})


def test_nan_in_chunk_or_gradient_is_an_error(tiny_pi05, make_pi05_obs):
    from causeway_core.policies.base import ActionUnnormalizer

    class PoisonedStats(ActionUnnormalizer):
        def __call__(self, normalized):
            return normalized * torch.tensor(float("nan"))

    adapter = PI05FrozenPolicy(tiny_pi05, layers=(LAYER,), unnormalizer=PoisonedStats())
    with pytest.raises(FloatingPointError, match="NaN"):
        adapter.decode(make_pi05_obs(13), None)
    with pytest.raises(FloatingPointError, match="NaN"):
        WriteEngine(adapter).step(make_pi05_obs(13), None, DIRS, {"position": 1.0})


def test_tokenizer_callable_builds_prompt_and_enforces_limit(tiny_pi05, make_pi05_obs):
    vocab = {}

    def word_ids(text):  # a stand-in tokenizer callable (the adapter accepts any str → ids)
        return [vocab.setdefault(w, len(vocab) + 1) for w in text.split()]

    adapter = PI05FrozenPolicy(tiny_pi05, layers=(LAYER,), tokenizer=word_ids)
    obs = {k: v for k, v in make_pi05_obs(14).items() if "language" not in k}
    spec_state = tiny_pi05.config.input_features["observation.state"].shape[0]
    obs["observation.state"] = torch.zeros(1, spec_state)
    with pytest.raises(ValueError, match="longer than the tokenizer limit"):
        adapter.decode(obs, "put the corn in the drawer please")  # 6 words + 8 state bins + 4 > 16
    short = PI05FrozenPolicy(tiny_pi05, layers=(LAYER,), tokenizer=lambda text: word_ids(text)[:10])
    chunk = short.decode(obs, "press the button")
    assert chunk.shape == (1, tiny_pi05.config.chunk_size, 7)


def _written_inputs(adapter, chans, gains):
    from causeway_core.write.objectives import objective_weights

    weights = torch.as_tensor(objective_weights(chans, DIRS), dtype=torch.float32)
    return weights, torch.tensor([gains[c] for c in chans], dtype=torch.float32)


def test_fused_written_chunk_equals_the_engine_step(tiny_pi05, make_pi05_obs, make_unnormalizer):
    """The sync-free form of one written step (what a CUDA graph captures) computes what
    WriteEngine.step does: same directions, same δ_t (Eq. 16), same final chunk."""
    from causeway_core.write.composition import compose_delta
    from causeway_core.write.engine import check_written

    adapter = _adapter(tiny_pi05, make_unnormalizer)
    engine = WriteEngine(adapter)
    chans, gains = ("position", "approach", "roll"), {"position": 0.8, "approach": 0.3, "roll": 0.1}
    torch.manual_seed(8)
    ctx = adapter.prepare(make_pi05_obs(8), None)
    units, values, norms, bare, _ = engine.channel_gradients(ctx, chans, DIRS)
    eager = engine.decode_with_delta(ctx, compose_delta(units, gains))
    out = engine.written_chunk(ctx, *_written_inputs(adapter, chans, gains))
    fused_norms = check_written(out, chans)
    torch.testing.assert_close(out["chunk"], eager, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(out["bare_chunk"], bare, rtol=0, atol=0)
    for i, c in enumerate(chans):
        torch.testing.assert_close(out["unit_gradients"][i], units[c], rtol=1e-5, atol=1e-7)
        assert fused_norms[c] == pytest.approx(norms[c], rel=1e-6)
        assert float(out["objectives"][i]) == pytest.approx(values[c], rel=1e-6)
    assert not torch.allclose(out["chunk"], out["bare_chunk"])


def test_whole_written_step_is_capture_safe(tiny_pi05, make_pi05_obs, make_unnormalizer):
    """CUDA-graph rehearsal on CPU: after one warm-up, prefix + gradient pass + batched VJPs +
    composition + final decode (and the bare prefix + decode) read no tensor value on the host and
    create no new host constants — the conditions torch.cuda.graph capture needs."""
    from causeway_core.write.cuda_graph import cached_host_constants, host_sync_guard
    from causeway_core.write.engine import check_written

    adapter = _adapter(tiny_pi05, make_unnormalizer)
    engine = WriteEngine(adapter)
    chans = ("position", "approach", "roll", "gripper")
    weights, _ = _written_inputs(adapter, chans, dict.fromkeys(chans, 0.0))
    gains = torch.tensor([0.8, 0.3, 0.1, 0.0])
    torch.manual_seed(9)
    obs = make_pi05_obs(9)
    batch = adapter.build_batch(obs, None)
    noise = torch.randn(1, tiny_pi05.config.chunk_size, tiny_pi05.config.max_action_dim)

    def written():
        return engine.written_chunk(adapter.context_from_batch(batch, noise), weights, gains)

    def bare():
        with torch.no_grad():
            return adapter.unnormalize(adapter.decode_from(adapter.context_from_batch(batch, noise)).float())

    with cached_host_constants() as constants:
        warm, warm_bare = written(), bare()
    with host_sync_guard(constants):
        out, again_bare = written(), bare()
    check_written(out, chans)
    torch.testing.assert_close(out["chunk"], warm["chunk"], rtol=0, atol=0)
    torch.testing.assert_close(again_bare, warm_bare, rtol=0, atol=0)
    with host_sync_guard(constants), pytest.raises(RuntimeError, match="host synchronisation"):
        bool(out["chunk"].sum() > 0)


def test_check_written_names_the_channel_with_a_zero_gradient(tiny_pi05, make_pi05_obs, make_unnormalizer):
    from causeway_core.write.engine import check_written

    adapter = _adapter(tiny_pi05, make_unnormalizer)
    torch.manual_seed(10)
    ctx = adapter.prepare(make_pi05_obs(10), None)
    out = WriteEngine(adapter).written_chunk(ctx, *_written_inputs(adapter, ("position", "roll"), {"position": 1.0, "roll": 0.5}))
    out["gradient_norms"] = torch.tensor([1.0, 0.0])
    with pytest.raises(FloatingPointError, match="'roll' is zero"):
        check_written(out, ("position", "roll"))
    out["gradient_norms"], out["chunk"] = torch.tensor([1.0, 1.0]), out["chunk"] * float("nan")
    with pytest.raises(FloatingPointError, match="with δ_t"):
        check_written(out, ("position", "roll"))
