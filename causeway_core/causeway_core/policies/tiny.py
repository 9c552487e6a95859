"""Shrunken configurations of the REAL LeRobot policy classes, built offline with random weights.

For CI (CPU tests) and the CPU latency mode: the classes, forward code, KV-cache path and sampling
loops are LeRobot's own; only widths, depths and image sizes are small. π0.5 hard-codes its Gemma
variants (``get_gemma_config``) and the SigLIP tower size inside ``PaliGemmaWithExpertModel``; the
builder swaps those two factories for the duration of construction only. SmolVLA reads its VLM
config and processor from ``config.vlm_model_name``; ``write_tiny_smolvlm_dir`` writes a tiny local
SmolVLM directory (config, word-level tokenizer, processor configs) for it, so nothing patches the
classes.
"""

from __future__ import annotations

import contextlib
import io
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


# --- SmolVLA ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TinySmolVLASpec:
    """A shrunken SmolVLM2 backbone + SmolVLA action expert (LeRobot's defaults in brackets).

    The text model is a Llama of ``text_depth`` layers; with ``self_attn_every_n_layers`` = 2 the
    expert alternates self-attention (even layers) and cross-attention to the VLM KV (odd layers),
    as SmolVLA does. Expert width = ``expert_width_multiplier`` × ``text_width``.
    """

    text_width: int = 64  # [960]
    text_depth: int = 4  # [32, truncated to num_vlm_layers = 16]
    num_heads: int = 4  # [15]
    num_kv_heads: int = 2  # [5]
    head_dim: int = 16  # [64]
    text_mlp: int = 128
    expert_width_multiplier: float = 0.75  # [0.75]
    self_attn_every_n_layers: int = 2  # [2]
    vision_width: int = 32  # [768]
    vision_depth: int = 1  # [12]
    image_size: int = 32  # [512]
    patch_size: int = 8  # [16]
    scale_factor: int = 2  # pixel-shuffle factor of the connector [4]
    chunk_size: int = 10  # [50]
    num_steps: int = 3  # K [10]
    action_dim: int = 7
    state_dim: int = 8
    max_dim: int = 8  # max_state_dim = max_action_dim [32]
    tokenizer_max_length: int = 16  # [48]
    cameras: tuple[str, ...] = ("observation.images.front", "observation.images.wrist")
    words: tuple[str, ...] = (
        "press", "the", "button", "put", "corn", "in", "drawer", "pick", "up", "cup", "open",
        "close", "shelf", "on", "a", "to", "please",
    )


# SmolVLM's processor reads these names off its tokenizer (``tokenizer.fake_image_token`` ...).
_SMOLVLM_SPECIAL = {
    "fake_image_token": "<fake_token_around_image>",
    "global_image_token": "<global-img>",
    "image_token": "<image>",
    "end_of_utterance_token": "<end_of_utterance>",
}


def write_tiny_smolvlm_dir(path, spec: TinySmolVLASpec = TinySmolVLASpec()):
    """Write a local SmolVLM model directory (config.json, tokenizer, image/video processor configs)
    that ``AutoConfig`` / ``AutoProcessor`` / ``AutoTokenizer.from_pretrained`` load offline.

    The tokenizer is a word-level ``tokenizers`` model built here (special tokens, ``spec.words``,
    and "\\n" as its own token, so LeRobot's newline-terminated task prompt tokenises fully; other
    words map to <unk>). No weights are written: SmolVLA builds the VLM from the config
    (``load_vlm_weights=False``). Returns the directory path.
    """
    from pathlib import Path

    from tokenizers import Regex, Tokenizer, models, pre_tokenizers
    from transformers import PreTrainedTokenizerFast, SmolVLMConfig, SmolVLMProcessor
    from transformers.models.smolvlm.image_processing_smolvlm import SmolVLMImageProcessor
    from transformers.models.smolvlm.video_processing_smolvlm import SmolVLMVideoProcessor

    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    tokens = ["<pad>", "<unk>", "<|im_start|>", *_SMOLVLM_SPECIAL.values(), "<video>", "\n", *spec.words]
    vocab = {t: i for i, t in enumerate(dict.fromkeys(tokens))}
    backend = Tokenizer(models.WordLevel(vocab=vocab, unk_token="<unk>"))
    backend.pre_tokenizer = pre_tokenizers.Sequence([
        pre_tokenizers.Split(Regex(r"[^\S\n]+"), behavior="removed"),  # whitespace except newline
        pre_tokenizers.Split("\n", behavior="isolated"),
    ])
    tokenizer = PreTrainedTokenizerFast(
        tokenizer_object=backend, unk_token="<unk>", pad_token="<pad>", bos_token="<|im_start|>",
        eos_token="<end_of_utterance>", extra_special_tokens=dict(_SMOLVLM_SPECIAL),
        model_max_length=spec.tokenizer_max_length * 4,
    )
    side = {"longest_edge": spec.image_size}
    processor = SmolVLMProcessor(
        image_processor=SmolVLMImageProcessor(do_image_splitting=False, size=side, max_image_size=side),
        tokenizer=tokenizer,
        video_processor=SmolVLMVideoProcessor(),
        image_seq_len=(spec.image_size // spec.patch_size) ** 2 // spec.scale_factor**2,
    )
    processor.save_pretrained(str(out))
    SmolVLMConfig(
        text_config=dict(
            model_type="llama", vocab_size=len(vocab), hidden_size=spec.text_width,
            intermediate_size=spec.text_mlp, num_hidden_layers=spec.text_depth,
            num_attention_heads=spec.num_heads, num_key_value_heads=spec.num_kv_heads,
            head_dim=spec.head_dim, max_position_embeddings=256, pad_token_id=vocab["<pad>"],
        ),
        vision_config=dict(
            hidden_size=spec.vision_width, intermediate_size=spec.vision_width * 2,
            num_hidden_layers=spec.vision_depth, num_attention_heads=2,
            image_size=spec.image_size, patch_size=spec.patch_size,
        ),
        scale_factor=spec.scale_factor,
        image_token_id=vocab["<image>"],
        pad_token_id=vocab["<pad>"],
    ).save_pretrained(str(out))
    return out


def build_tiny_smolvla(vlm_dir, spec: TinySmolVLASpec = TinySmolVLASpec(), seed: int = 0, device: str = "cpu"):
    """A SmolVLAPolicy (LeRobot's class) whose VLM config and processor come from ``vlm_dir``
    (see ``write_tiny_smolvlm_dir``), random weights, ``load_vlm_weights=False``: nothing is
    fetched. ``HF_HUB_OFFLINE`` is honoured by transformers; a hub id here would fail offline."""
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot.policies.smolvla.configuration_smolvla import SmolVLAConfig
    from lerobot.policies.smolvla.modeling_smolvla import SmolVLAPolicy

    features = {k: PolicyFeature(type=FeatureType.VISUAL, shape=(3, spec.image_size, spec.image_size)) for k in spec.cameras}
    features["observation.state"] = PolicyFeature(type=FeatureType.STATE, shape=(spec.state_dim,))
    config = SmolVLAConfig(
        input_features=features,
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(spec.action_dim,))},
        chunk_size=spec.chunk_size,
        n_action_steps=spec.chunk_size,
        num_steps=spec.num_steps,
        vlm_model_name=str(vlm_dir),
        load_vlm_weights=False,
        resize_imgs_with_padding=(spec.image_size, spec.image_size),
        tokenizer_max_length=spec.tokenizer_max_length,
        num_vlm_layers=spec.text_depth,
        self_attn_every_n_layers=spec.self_attn_every_n_layers,
        expert_width_multiplier=spec.expert_width_multiplier,
        max_state_dim=spec.max_dim,
        max_action_dim=spec.max_dim,
        device=device,
    )
    torch.manual_seed(seed)
    with contextlib.redirect_stdout(io.StringIO()):  # SmolVLMWithExpertModel prints "Reducing the number of VLM layers"
        policy = SmolVLAPolicy(config)
    return policy.to(device).eval()
