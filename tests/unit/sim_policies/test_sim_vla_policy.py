"""The sim VLA policies as LeRobot policies: config checks, heads, write site (Eq. 6), save/load."""

from __future__ import annotations

import json

import pytest
import torch

pytestmark = pytest.mark.models


def _features(size=32, state_dim=8):
    from lerobot.configs.types import FeatureType, PolicyFeature

    inputs = {
        "observation.images.front": PolicyFeature(FeatureType.VISUAL, (3, size, size)),
        "observation.images.wrist": PolicyFeature(FeatureType.VISUAL, (3, size, size)),
        "observation.state": PolicyFeature(FeatureType.STATE, (state_dim,)),
    }
    return inputs, {"action": PolicyFeature(FeatureType.ACTION, (7,))}


def _small_config(head, **kw):
    from causeway_core.policies.sim_vla import SimVLAConfig

    inputs, outputs = _features()
    base = dict(head_type=head, input_features=inputs, output_features=outputs, device="cpu", image_size=32,
                dim_model=32, dim_action=32, n_heads=4, n_context_layers=1, n_decoder_layers=2, write_layer=1,
                num_flow_steps=4, num_ddim_steps=3, num_train_timesteps=20)
    base.update(kw)
    return SimVLAConfig(**base)


def _batch(b=2):
    torch.manual_seed(0)
    return {
        "observation.images.front": torch.rand(b, 3, 32, 32),
        "observation.images.wrist": torch.rand(b, 3, 32, 32),
        "observation.state": torch.randn(b, 8),
        "task": ["press the button", "put the corn in the drawer"][:b],
        "action": torch.randn(b, 16, 7),
        "action_is_pad": torch.zeros(b, 16, dtype=torch.bool),
    }


def test_config_is_registered_and_validates():
    from lerobot.configs import PreTrainedConfig

    from causeway_core.policies.sim_vla import SimVLAConfig

    assert PreTrainedConfig.get_choice_class("causeway_sim_vla") is SimVLAConfig
    with pytest.raises(ValueError, match="head_type"):
        _small_config("transformer")
    with pytest.raises(ValueError, match="n_action_steps"):
        _small_config("parallel", n_action_steps=20)
    with pytest.raises(ValueError, match="write_layer"):
        _small_config("flow", write_layer=2)
    assert _small_config("parallel").num_decoding_steps == 1
    assert _small_config("flow").num_decoding_steps == 4
    assert _small_config("diffusion").num_decoding_steps == 3


@pytest.mark.parametrize("head", ["parallel", "flow", "diffusion"])
def test_head_trains_decodes_and_exposes_write_site(head):
    from causeway_core.policies.sim_vla import SimVLAPolicy
    from causeway_core.write.site import DeltaInjection

    policy = SimVLAPolicy(_small_config(head))
    batch = _batch()
    policy.train()
    loss, info = policy.forward(batch)
    assert torch.isfinite(loss) and info["loss"] > 0
    loss.backward()
    site_params = list(policy.get_submodule(policy.write_site().layer_paths[0]).parameters())
    assert all(p.grad is not None for p in site_params)

    policy.eval()
    site = policy.write_site()
    modules = site.resolve(policy)
    torch.manual_seed(3)
    bare = policy.predict_action_chunk(batch)
    assert bare.shape == (2, 16, 7)
    # δ = 0 written at every decoding step leaves the chunk bit-for-bit unchanged; calls = K
    with DeltaInjection(modules, site, torch.zeros(policy.hidden_dim)) as inj:
        torch.manual_seed(3)
        zero = policy.predict_action_chunk(batch)
    assert inj.calls == [policy.num_decoding_steps]
    assert torch.equal(bare, zero)
    # a non-zero δ changes the decoded chunk (random direction: a constant vector would be removed
    # by the next LayerNorm's mean subtraction)
    with DeltaInjection(modules, site, torch.randn(policy.hidden_dim, generator=torch.Generator().manual_seed(0))):
        torch.manual_seed(3)
        pushed = policy.predict_action_chunk(batch)
    assert (pushed - bare).abs().max() > 1e-4


def test_language_changes_the_context():
    from causeway_core.policies.sim_vla import SimVLAPolicy

    policy = SimVLAPolicy(_small_config("parallel")).eval()
    b = _batch(1)
    a = policy.predict_action_chunk(b)
    b["task"] = ["put the bowl on the shelf"]
    c = policy.predict_action_chunk(b)
    assert (a - c).abs().max() > 1e-6


def test_bad_batches_are_clear_errors():
    from causeway_core.policies.sim_vla import SimVLAPolicy

    policy = SimVLAPolicy(_small_config("parallel")).eval()
    b = _batch(2)
    del b["task"]
    with pytest.raises(ValueError, match="task"):
        policy.predict_action_chunk(b)
    b = _batch(2)
    b.pop("observation.images.wrist")
    with pytest.raises(ValueError, match="observation.images.wrist"):
        policy.predict_action_chunk(b)
    b = _batch(2)
    b["task"] = ["press the button"]
    with pytest.raises(ValueError, match="instructions"):
        policy.predict_action_chunk(b)
    b = _batch(2)
    b["action"] = torch.randn(2, 10, 7)
    with pytest.raises(ValueError, match="action batch"):
        policy.forward(b)


def test_instruction_encoder_is_the_frozen_minilm(tmp_path):
    from causeway_core.policies.sim_vla.instruction_encoder import InstructionEncoder

    enc = InstructionEncoder()
    e = enc.encode(["press the button", "put the corn in the drawer", "press the button"])
    assert e.shape == (3, 384)
    assert torch.allclose(e.norm(dim=-1), torch.ones(3), atol=1e-4)
    assert torch.equal(e[0], e[2])
    assert (e[0] - e[1]).norm() > 0.1
    enc.save(tmp_path / "emb.json")
    other = InstructionEncoder()
    other.load(tmp_path / "emb.json")
    assert torch.equal(other.encode(["press the button"])[0], e[0])
    with pytest.raises(ValueError, match="non-empty"):
        enc.encode([""])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"x": [0.0, 1.0]}))
    with pytest.raises(ValueError, match="shape"):
        other.load(bad)


def test_random_shift_is_a_per_image_crop_of_the_replicate_padded_batch():
    import torch.nn.functional as F

    from causeway_core.policies.sim_vla.training_data import random_shift

    x = torch.rand(5, 3, 8, 8)
    offsets = torch.tensor([[0, 4, 2, 1, 3], [4, 0, 2, 3, 1]])
    out = random_shift(x, 2, offsets)
    padded = F.pad(x, (2, 2, 2, 2), mode="replicate")
    for i in range(5):
        r, c = int(offsets[0, i]), int(offsets[1, i])
        assert torch.equal(out[i], padded[i, :, r:r + 8, c:c + 8])
    assert torch.equal(random_shift(x, 2, torch.full((2, 5), 2)), x)  # centred crop = identity


def test_ddim_decoding_tolerates_small_noise_prediction_errors():
    """An ε-predictor off by 1 % must give a chunk near the clean one. (Regression: starting DDIM at
    the last training step, ᾱ ≈ 2e-7, amplified such errors into chunks ~100 std off.)"""
    from causeway_core.policies.sim_vla import SimVLAPolicy

    policy = SimVLAPolicy(_small_config("diffusion", num_train_timesteps=100, num_ddim_steps=10)).eval()
    model = policy.model
    steps = model.ddim_timesteps()
    assert len(steps) == 10 and steps[-1] == 0 and steps == sorted(steps, reverse=True)
    ac = model.alphas_cumprod[steps]
    assert float(((1 - ac) / ac).sqrt().max()) < 10  # an ε error is amplified at most 10x into x0
    clean = torch.randn(2, 16, 7)
    n_train = model.config.num_train_timesteps

    def noisy_oracle(context, x, t):  # the true ε of x for the step t encodes, plus 1 % error
        a_t = model.alphas_cumprod[int(round(float(t[0]) * n_train))]
        eps = (x - a_t.sqrt() * clean) / (1 - a_t).sqrt()
        return eps + 0.01 * torch.randn_like(eps)

    model.head_output = noisy_oracle
    torch.manual_seed(0)
    chunk = model.decode(torch.zeros(2, 4, model.config.dim_model))
    assert (chunk - clean).abs().max() < 0.1


@pytest.mark.parametrize("eta", [0.0, 1.0])
def test_ddim_eta_keeps_the_noise_marginals_and_injects_fresh_noise_only_when_positive(eta):
    """With the true ε (an oracle), every DDIM step's input is √ᾱ_t·x0 + √(1−ᾱ_t)·n with n of unit
    variance, for any η (Song et al. 2021: the marginals are DDPM's). η = 0 keeps n the initial noise
    throughout; η = 1 replaces part of it at every step. Both end at x0, and the same seed gives the
    same chunk bit for bit (the write engine's gradient pass and final decode rely on it)."""
    from causeway_core.policies.sim_vla import SimVLAPolicy

    model = SimVLAPolicy(_small_config("diffusion", num_train_timesteps=100, num_ddim_steps=10, ddim_eta=eta)).model
    clean = torch.randn(64, 16, 7)
    n_train = model.config.num_train_timesteps
    residuals = []

    def oracle(context, x, t):
        a_t = model.alphas_cumprod[int(round(float(t[0]) * n_train))]
        n = (x - a_t.sqrt() * clean) / (1 - a_t).sqrt()
        residuals.append(n)
        return n

    model.head_output = oracle
    torch.manual_seed(3)
    chunk = model.decode(torch.zeros(64, 4, model.config.dim_model))
    assert torch.allclose(chunk, clean, atol=1e-4)
    first = residuals[0]
    for n in residuals:
        assert abs(float(n.std()) - 1.0) < 0.05
    correlation = float((first * residuals[-1]).mean())
    if eta == 0.0:
        assert correlation > 0.999
    else:
        assert correlation < 0.5
    torch.manual_seed(3)
    assert torch.equal(model.decode(torch.zeros(64, 4, model.config.dim_model)), chunk)


@pytest.mark.parametrize("action_mode", ["MEAN_STD", "MIN_MAX"])
def test_ddim_clips_the_x0_estimate_to_the_min_max_box_only_for_min_max_actions(action_mode):
    """With min-max-normalised actions the demos lie in [-1, 1], and every DDIM step's x0 estimate is
    clipped to that box (Diffusion Policy's clip_sample): an ε-predictor that overshoots cannot take
    the chunk outside the demonstrated range, and a chunk inside it is decoded exactly as without the
    clip. Mean-std actions have no box: nothing is clipped."""
    from lerobot.configs import NormalizationMode

    from causeway_core.policies.sim_vla import SimVLAPolicy

    modes = {"VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.MEAN_STD,
             "ACTION": NormalizationMode[action_mode]}
    model = SimVLAPolicy(_small_config("diffusion", num_train_timesteps=100, num_ddim_steps=10,
                                       normalization_mapping=modes)).model
    n_train = model.config.num_train_timesteps
    inside = torch.rand(8, 16, 7) * 1.8 - 0.9
    outside = inside.clone()
    outside[..., 0] = 3.0  # an x0 the ε-predictor drives beyond the box

    def oracle_of(clean):
        def oracle(context, x, t):
            a_t = model.alphas_cumprod[int(round(float(t[0]) * n_train))]
            return (x - a_t.sqrt() * clean) / (1 - a_t).sqrt()
        return oracle

    context = torch.zeros(8, 4, model.config.dim_model)
    model.head_output = oracle_of(inside)
    torch.manual_seed(5)
    assert torch.allclose(model.decode(context), inside, atol=1e-4)
    model.head_output = oracle_of(outside)
    torch.manual_seed(5)
    chunk = model.decode(context)
    if action_mode == "MIN_MAX":
        assert float(chunk.abs().max()) <= 1.0
        assert torch.allclose(chunk[..., 0], torch.ones(8, 16), atol=1e-4)
    else:
        assert torch.allclose(chunk, outside, atol=1e-4)


def test_ddim_eta_outside_zero_one_is_refused():
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="ddim_eta"):
            _small_config("diffusion", ddim_eta=bad)
