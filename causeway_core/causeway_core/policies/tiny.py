"""Shrunken configurations of the REAL LeRobot policy classes, built offline with random weights.

For CI (CPU tests) and the CPU latency mode: the classes, forward code, KV-cache path and sampling
loops are LeRobot's own; only widths, depths and image sizes are small. π0.5 hard-codes its Gemma
variants (``get_gemma_config``) and the SigLIP tower size inside ``PaliGemmaWithExpertModel``; the
builder swaps those two factories for the duration of construction only.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class TinyPI05Spec:
    vlm_width: int = 64
    expert_width: int = 32
    depth: int = 4  # VLM and expert must have equal depth: expert layer i attends to VLM layer i's KV
    mlp_mult: int = 2
    num_heads: int = 8  # PaliGemmaWithExpert's joint-attention path hard-codes 8 heads
    head_dim: int = 8
    vision_width: int = 32
    vision_depth: int = 1
    image_size: int = 32
    patch_size: int = 16
    chunk_size: int = 10
    num_steps: int = 3
    action_dim: int = 7
    state_dim: int = 8
    tokenizer_max_length: int = 16
    cameras: tuple[str, ...] = ("observation.images.front", "observation.images.wrist")


@contextlib.contextmanager
def _shrunken_pi05_factories(spec: TinyPI05Spec):
    from lerobot.policies.pi05 import modeling_pi05 as m

    real_get, real_vlm = m.get_gemma_config, m.PaliGemmaForConditionalGenerationWithPiGemma

    def tiny_gemma(variant: str):
        width = spec.vlm_width if variant == "gemma_2b" else spec.expert_width
        return m.GemmaConfig(width=width, depth=spec.depth, mlp_dim=width * spec.mlp_mult,
                             num_heads=spec.num_heads, num_kv_heads=1, head_dim=spec.head_dim)

    def tiny_vlm(config):
        v = config.vision_config
        v.hidden_size, v.intermediate_size = spec.vision_width, spec.vision_width * 2
        v.num_hidden_layers, v.num_attention_heads = spec.vision_depth, 2
        v.patch_size, v.projection_dim = spec.patch_size, spec.vlm_width
        config.projection_dim = spec.vlm_width
        config.hidden_size = spec.vlm_width
        return real_vlm(config)

    m.get_gemma_config, m.PaliGemmaForConditionalGenerationWithPiGemma = tiny_gemma, tiny_vlm
    try:
        yield
    finally:
        m.get_gemma_config, m.PaliGemmaForConditionalGenerationWithPiGemma = real_get, real_vlm


def build_tiny_pi05(spec: TinyPI05Spec = TinyPI05Spec(), seed: int = 0, dtype: str = "float32", device: str = "cpu"):
    """A PI05Policy (LeRobot's class) with tiny Gemma/SigLIP, random weights."""
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot.policies.pi05.configuration_pi05 import PI05Config
    from lerobot.policies.pi05.modeling_pi05 import PI05Policy

    features = {k: PolicyFeature(type=FeatureType.VISUAL, shape=(3, spec.image_size, spec.image_size)) for k in spec.cameras}
    features["observation.state"] = PolicyFeature(type=FeatureType.STATE, shape=(spec.state_dim,))
    config = PI05Config(
        input_features=features,
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(spec.action_dim,))},
        chunk_size=spec.chunk_size,
        n_action_steps=spec.chunk_size,
        num_inference_steps=spec.num_steps,
        image_resolution=(spec.image_size, spec.image_size),
        tokenizer_max_length=spec.tokenizer_max_length,
        dtype=dtype,
        device=device,
    )
    torch.manual_seed(seed)
    with _shrunken_pi05_factories(spec):
        policy = PI05Policy(config)
    _randomise_zero_inits(policy, seed)
    return policy.to(device).eval()


def _randomise_zero_inits(module: torch.nn.Module, seed: int) -> None:
    """π0.5 zero-initialises the AdaRMS modulation (an untrained identity); give every zero weight
    small random values so random-weight models have non-degenerate gradients, as trained ones do."""
    gen = torch.Generator().manual_seed(seed + 1)
    with torch.no_grad():
        for p in module.parameters():
            if p.numel() > 0 and float(p.detach().abs().max()) == 0.0:
                p.copy_((torch.randn(p.shape, generator=gen) * 0.02).to(p.dtype))


def build_tiny_act(chunk_size: int = 10, dim_model: int = 32, image_size: int = 32, state_dim: int = 8,
                   action_dim: int = 7, seed: int = 0, device: str = "cpu"):
    """An ACTPolicy (LeRobot's class) with a small transformer, resnet18 backbone with random
    weights (no torchvision download), one camera."""
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy

    config = ACTConfig(
        input_features={
            "observation.images.front": PolicyFeature(type=FeatureType.VISUAL, shape=(3, image_size, image_size)),
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(state_dim,)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))},
        chunk_size=chunk_size,
        n_action_steps=chunk_size,
        dim_model=dim_model,
        n_heads=4,
        dim_feedforward=64,
        n_encoder_layers=1,
        n_decoder_layers=2,
        use_vae=False,
        pretrained_backbone_weights=None,
        device=device,
    )
    torch.manual_seed(seed)
    return ACTPolicy(config).to(device).eval()
