"""Representation write through LeRobot's real SmolVLAPolicy (tiny SmolVLM written to a tmp dir,
random weights, CPU, no network).

Paper Sec. IV-A: δ broadcast to all action tokens at every decoding step (Eq. 6), gradients
through the complete K-step decode (Eq. 7), unit channel directions (Eq. 11), final decode from
the shifted representation (Eq. 16).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from causeway_core.policies.lerobot_smolvla import SmolVLAFrozenPolicy
from causeway_core.policies.tiny import TinySmolVLASpec, build_tiny_smolvla, write_tiny_smolvlm_dir
from causeway_core.write.engine import WriteEngine, WriteEngineConfig
from causeway_core.write.objectives import channel_objectives
from causeway_core.write.site import DeltaInjection

pytestmark = pytest.mark.models

SPEC = TinySmolVLASpec()
LAYER = 2  # of the tiny expert's 4 (a self-attention layer; 1 and 3 cross-attend to the VLM KV)
U_P = np.array([0.8, 0.0, -0.6])
DIRS = {"position": U_P, "approach": np.array([0.0, 1.0, 0.0]), "roll": np.array([0.0, 0.0, 1.0])}


@pytest.fixture(scope="module")
def vlm_dir(tmp_path_factory):
    return write_tiny_smolvlm_dir(tmp_path_factory.mktemp("tiny_smolvlm"), SPEC)


@pytest.fixture(scope="module")
def tiny_smolvla(vlm_dir):
    return build_tiny_smolvla(vlm_dir, SPEC, seed=0)


def smolvla_obs(seed: int = 0, n_tokens: int | None = 5, batch: int = 1) -> dict:
    g = torch.Generator().manual_seed(seed)
    obs = {k: torch.rand(batch, 3, SPEC.image_size, SPEC.image_size, generator=g) for k in SPEC.cameras}
    obs["observation.state"] = torch.randn(batch, SPEC.state_dim, generator=g)
    if n_tokens is not None:
        obs["observation.language.tokens"] = torch.randint(0, 20, (batch, n_tokens), generator=g)
        obs["observation.language.attention_mask"] = torch.ones(batch, n_tokens, dtype=torch.bool)
    return obs


def _adapter(policy, make_unnormalizer, layers=(LAYER,)):
    return SmolVLAFrozenPolicy(policy, layers=layers, unnormalizer=make_unnormalizer())


def test_built_offline_from_the_local_vlm_dir(tiny_smolvla, vlm_dir):
    vwe = tiny_smolvla.model.vlm_with_expert
    assert type(tiny_smolvla).__name__ == "SmolVLAPolicy" and tiny_smolvla.config.vlm_model_name == str(vlm_dir)
    assert type(vwe.processor).__name__ == "SmolVLMProcessor"
    assert vwe.config.text_config.hidden_size == SPEC.text_width
    assert len(vwe.lm_expert.layers) == SPEC.text_depth
    assert vwe.expert_hidden_size == int(SPEC.text_width * SPEC.expert_width_multiplier)


def test_bare_decode_with_zero_delta_equals_unhooked_policy_bit_for_bit(tiny_smolvla):
    obs = smolvla_obs(1)
    adapter = SmolVLAFrozenPolicy(tiny_smolvla, layers=(LAYER,))
    torch.manual_seed(7)
    reference = tiny_smolvla.predict_action_chunk({k: v.clone() for k, v in obs.items()})
    torch.manual_seed(7)
    hooked = adapter.decode(obs, None, delta=torch.zeros(adapter.hidden_dim))
    torch.manual_seed(7)
    plain = adapter.decode(obs, None)
    assert reference.shape == (1, SPEC.chunk_size, SPEC.action_dim)
    assert torch.equal(reference, hooked) and torch.equal(reference, plain)
    torch.manual_seed(8)  # and the noise is really seeded: another seed gives another chunk
    assert not torch.equal(adapter.decode(obs, None), reference)


def test_delta_reaches_the_action_tokens_at_every_step_and_changes_the_chunk(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer, layers=(1, LAYER))  # a cross- and a self-attn layer
    engine = WriteEngine(adapter)
    seen = []
    handles = [m.register_forward_hook(lambda _m, _i, out: seen.append(tuple(out.shape)))
               for m in adapter.site_modules()]
    try:
        torch.manual_seed(0)
        ctx = adapter.prepare(smolvla_obs(2), None)
        assert seen == []  # the prefix prefill never runs the expert
        _, _, _, bare, calls = engine.channel_gradients(ctx, ("position",), DIRS)
    finally:
        for h in handles:
            h.remove()
    assert calls == [adapter.num_decoding_steps] * 2  # K calls per site layer
    assert seen == [(1, SPEC.chunk_size, adapter.hidden_dim)] * (2 * adapter.num_decoding_steps)
    shifted = engine.decode_with_delta(ctx, torch.full((adapter.hidden_dim,), 0.5))
    assert not torch.allclose(shifted, bare)


def test_delta_at_the_mlp_is_added_to_the_layer_output_on_every_action_token(tiny_smolvla):
    """Eq. 6 at the residual stream: what enters expert layer L+1 in the first denoising step is
    h_L + 1_N δᵀ (same x_1, so only δ differs)."""
    adapter = SmolVLAFrozenPolicy(tiny_smolvla, layers=(LAYER,))
    nxt = tiny_smolvla.model.vlm_with_expert.lm_expert.layers[LAYER + 1].input_layernorm
    captured = []
    handle = nxt.register_forward_pre_hook(lambda _m, args: captured.append(args[0].detach().clone()))
    delta = torch.randn(adapter.hidden_dim, generator=torch.Generator().manual_seed(11))
    try:
        torch.manual_seed(6)
        ctx = adapter.prepare(smolvla_obs(9), None)
        with torch.no_grad():
            adapter.decode_from(ctx)
            first_bare = captured[0]
            captured.clear()
            with DeltaInjection(adapter.site_modules(), adapter.write_site, delta):
                adapter.decode_from(ctx)
            first_written = captured[0]
    finally:
        handle.remove()
    assert first_bare.shape == (1, SPEC.chunk_size, adapter.hidden_dim)
    torch.testing.assert_close(first_written - first_bare, delta.expand_as(first_bare), rtol=0, atol=1e-5)


def test_gradient_nonzero_and_matches_finite_difference(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer)
    engine = WriteEngine(adapter)
    torch.manual_seed(1)
    ctx = adapter.prepare(smolvla_obs(3), None)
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
    assert abs(analytic) > 1e-3 * norms["position"]  # a direction the objective actually varies along
    assert fd == pytest.approx(analytic, rel=2e-2, abs=1e-6 * norms["position"])


def test_batched_and_per_channel_vjps_agree(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer)
    torch.manual_seed(2)
    ctx = adapter.prepare(smolvla_obs(4), None)
    chans = ("position", "approach", "roll")
    batched = WriteEngine(adapter, WriteEngineConfig(vjp="batched")).channel_gradients(ctx, chans, DIRS)[0]
    looped = WriteEngine(adapter, WriteEngineConfig(vjp="per_channel")).channel_gradients(ctx, chans, DIRS)[0]
    for c in chans:
        torch.testing.assert_close(batched[c], looped[c], rtol=1e-4, atol=1e-6)


def test_position_channel_moves_decoded_translation_along_u_p(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer)
    engine = WriteEngine(adapter)
    torch.manual_seed(3)
    result = engine.step(smolvla_obs(5), None, DIRS, {"position": 0.05})
    moved = (result.chunk - result.bare_chunk)[0, :, 0:3].sum(dim=0).numpy()
    assert float(moved @ U_P) > 0.0
    assert result.layer_calls == [adapter.num_decoding_steps]


def test_weights_untouched_no_grads_and_flags_restored(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer)
    before = {k: v.clone() for k, v in tiny_smolvla.state_dict().items()}
    flags = {n: p.requires_grad for n, p in tiny_smolvla.named_parameters()}
    assert any(flags.values())  # SmolVLA leaves its expert trainable: the freeze really has work to do
    torch.manual_seed(4)
    WriteEngine(adapter).step(smolvla_obs(6), None, DIRS, {"position": 1.0, "approach": 0.5, "roll": 0.2})
    after = tiny_smolvla.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert {n: p.requires_grad for n, p in tiny_smolvla.named_parameters()} == flags
    assert all(p.grad is None for p in tiny_smolvla.parameters())


def test_hooks_removed_and_prefix_cache_intact_when_decoding_raises(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer)
    site_layer = adapter.site_modules()[0]
    flags = {n: p.requires_grad for n, p in tiny_smolvla.named_parameters()}
    torch.manual_seed(5)
    ctx = adapter.prepare(smolvla_obs(7), None)
    with torch.no_grad():
        before = adapter.decode_from(ctx)
    state = {"n": 0}

    def explode(*_):  # in the second denoising step, after its self-attn layers appended suffix K/V
        state["n"] += 1  # to the cache and before denoise_step crops it back
        if state["n"] == 2:
            raise RuntimeError("boom mid-decode")

    handle = tiny_smolvla.model.vlm_with_expert.lm_expert.norm.register_forward_hook(explode)
    try:
        with pytest.raises(RuntimeError, match="boom mid-decode"):
            WriteEngine(adapter).channel_gradients(ctx, ("position",), DIRS)
    finally:
        handle.remove()
    assert len(site_layer._forward_hooks) == 0
    assert {n: p.requires_grad for n, p in tiny_smolvla.named_parameters()} == flags
    with torch.no_grad():
        assert torch.equal(adapter.decode_from(ctx), before)  # the context's cache was not corrupted


def test_instruction_path_matches_lerobot_preprocessor(tiny_smolvla):
    """The adapter's own prompt/tokenisation and LeRobot's SmolVLA preprocessor (NewLine + tokenizer
    from the same local dir) give the same tokens and hence the same chunk."""
    from lerobot.policies.smolvla.processor_smolvla import make_smolvla_pre_post_processors

    pre, _ = make_smolvla_pre_post_processors(tiny_smolvla.config, dataset_stats=None)
    obs = smolvla_obs(8, n_tokens=None)
    lerobot_batch = pre({**{k: v[0] for k, v in obs.items()}, "task": "press the button"})
    tokens = lerobot_batch["observation.language.tokens"]
    assert tokens.shape == (1, 4) and int(tokens[0, -1]) == tiny_smolvla.model.vlm_with_expert.processor.tokenizer.convert_tokens_to_ids("\n")
    adapter = SmolVLAFrozenPolicy(tiny_smolvla, layers=(LAYER,))
    torch.manual_seed(9)
    own = adapter.decode(obs, "press the button")
    torch.manual_seed(9)
    pretok = adapter.decode({**obs, "observation.language.tokens": tokens,
                             "observation.language.attention_mask": lerobot_batch["observation.language.attention_mask"]}, None)
    via_pre = SmolVLAFrozenPolicy(tiny_smolvla, layers=(LAYER,),
                                  preprocess=lambda o, ins: pre({**{k: v[0] for k, v in o.items()}, "task": ins}))
    torch.manual_seed(9)
    piped = via_pre.decode(obs, "press the button")
    assert torch.equal(own, pretok) and torch.equal(own, piped)
    torch.manual_seed(9)
    assert not torch.equal(adapter.decode(obs, "open the drawer"), own)  # the instruction matters


def test_bad_inputs_get_clear_errors(tiny_smolvla, make_unnormalizer):
    adapter = _adapter(tiny_smolvla, make_unnormalizer)
    with pytest.raises(ValueError, match="layer 99"):
        SmolVLAFrozenPolicy(tiny_smolvla, layers=(99,))
    with pytest.raises(ValueError, match="at least one"):
        SmolVLAFrozenPolicy(tiny_smolvla, layers=())
    with pytest.raises(ValueError, match="empty"):
        adapter.decode({}, "press the button")
    bad = smolvla_obs(10)
    bad["observation.images.front"] = torch.rand(1, 3, 16, 16)
    with pytest.raises(ValueError, match="observation.images.front"):
        adapter.decode(bad, None)
    no_state = {k: v for k, v in smolvla_obs(11).items() if k != "observation.state"}
    with pytest.raises(ValueError, match="observation.state"):
        adapter.decode(no_state, None)
    no_cams = {k: v for k, v in smolvla_obs(11).items() if "images" not in k}
    with pytest.raises(ValueError, match="none of the camera images"):
        adapter.decode(no_cams, None)
    with pytest.raises(ValueError, match="longer than the tokenizer limit"):
        adapter.decode(smolvla_obs(12, n_tokens=SPEC.tokenizer_max_length + 1), None)
    with pytest.raises(ValueError, match="longer than the tokenizer limit"):
        adapter.decode(smolvla_obs(12, n_tokens=None), " ".join(["press"] * SPEC.tokenizer_max_length))
    with pytest.raises(ValueError, match="instruction is empty"):
        adapter.decode(smolvla_obs(13, n_tokens=None), "  ")
    out_of_vocab = smolvla_obs(14)
    out_of_vocab["observation.language.tokens"][0, 0] = 10_000
    with pytest.raises(ValueError, match="token ids"):
        adapter.decode(out_of_vocab, None)
    nan_obs = smolvla_obs(15)
    nan_obs["observation.images.wrist"][0, 0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        adapter.decode(nan_obs, None)
    with pytest.raises(ValueError, match="zero or non-finite"):
        WriteEngine(adapter).step(smolvla_obs(16), None, {**DIRS, "approach": np.zeros(3)}, {"approach": 1.0})


def test_cpg_baseline_steers_every_denoising_velocity(tiny_smolvla):
    """Sec. V-A baseline 2 on SmolVLA: the flow-matching path (per-step v_A + w (v_B − v_A))."""
    from causeway_core import baselines

    adapter = SmolVLAFrozenPolicy(tiny_smolvla, layers=(LAYER,))
    obs_b = smolvla_obs(17)
    obs_a = {**obs_b, "observation.language.tokens": smolvla_obs(18)["observation.language.tokens"]}
    torch.manual_seed(0)
    bare_b = baselines.bare_switch(adapter, obs_b, None)
    torch.manual_seed(0)
    cpg1 = baselines.cpg_decode(adapter, obs_b, None, None, baselines.CPGConfig(weight=1.0), obs_a=obs_a)
    torch.testing.assert_close(cpg1, bare_b, rtol=1e-5, atol=1e-6)
    torch.manual_seed(0)
    cpg2 = baselines.cpg_decode(adapter, obs_b, None, None, baselines.CPGConfig(weight=2.0), obs_a=obs_a)
    assert not torch.allclose(cpg2, bare_b)
