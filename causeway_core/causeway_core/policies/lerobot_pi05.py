"""LeRobot π0.5 adapter (flow matching, K Euler steps; paper Sec. IV-A, V-A: write at layer 15 of
the 18-layer action expert).

Write site: ``model.paligemma_with_expert.gemma_expert.model.layers[i]`` (batch-first (B, T, D);
the expert's suffix holds exactly the H = chunk_size action tokens, so N = H).

Decoding mirrors ``PI05Pytorch.sample_actions`` (noise drawn first from the global RNG, prefix
prefill, then ``euler_integrate`` over ``denoise_step``), split so that the prefix (SigLIP + Gemma
VLM over images and language) runs ONCE under ``no_grad`` and its KV cache is reused by every
decode — the gradient pass and the final decode. ``denoise_step`` clones the cache each step, so
the cache is never mutated. No gradient reaches the prefix.

Language: pre-tokenised input (``observation.language.tokens`` / ``.attention_mask`` in obs), or a
``tokenizer`` callable / local tokenizer directory — never the hub.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import torch

from causeway_core.policies.base import (
    LANGUAGE_MASK_KEY,
    LANGUAGE_TOKENS_KEY,
    ActionUnnormalizer,
    DecodeContext,
    FrozenPolicy,
    IdentityUnnormalizer,
    LeRobotUnnormalizer,
    camera_images,
    pretokenised_language,
    require_tensor,
)
from causeway_core.write.site import WriteSite

TOKENS_KEY, MASK_KEY = LANGUAGE_TOKENS_KEY, LANGUAGE_MASK_KEY
PAPER_LAYER = 15
EXPERT_LAYERS = "model.paligemma_with_expert.gemma_expert.model.layers"

Tokenizer = Callable[[str], Sequence[int]]


def pi05_write_site(policy, layers: Sequence[int] = (PAPER_LAYER,)) -> WriteSite:
    n = len(policy.model.paligemma_with_expert.gemma_expert.model.layers)
    for i in layers:
        if not 0 <= i < n:
            raise ValueError(f"π0.5 write site names expert layer {i}, but the action expert has {n} layers")
    return WriteSite(
        layer_paths=tuple(f"{EXPERT_LAYERS}.{i}" for i in layers),
        token_axis=1,
        num_action_tokens=policy.config.chunk_size,
    )


def load_unnormalizer(checkpoint_dir: str | Path, config: Any) -> ActionUnnormalizer:
    """The checkpoint's own action unnormaliser (``policy_postprocessor.json`` + stats), offline."""
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

    post = PolicyProcessorPipeline.from_pretrained(
        pretrained_model_name_or_path=str(checkpoint_dir),
        config_filename="policy_postprocessor.json",
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return LeRobotUnnormalizer.from_postprocessor(post)


def local_tokenizer(path: str | Path) -> Tokenizer:
    """A tokenizer loaded from a local directory only (transformers, ``local_files_only``)."""
    from transformers import AutoTokenizer

    tok = AutoTokenizer.from_pretrained(str(path), local_files_only=True)
    return lambda text: tok(text, add_special_tokens=True)["input_ids"]


class PI05FrozenPolicy(FrozenPolicy):
    """π0.5 through LeRobot's PI05Policy, with the write at expert layer(s) ``layers``.

    tokenizer: callable str → token ids for the full π0.5 prompt (built here as
        ``"Task: {instruction}, State: {discretised state};\\nAction: "`` — openpi's format), or
        None when every obs carries pre-tokenised ``observation.language.tokens``.
    """

    def __init__(
        self,
        policy,
        layers: Sequence[int] = (PAPER_LAYER,),
        unnormalizer: ActionUnnormalizer | None = None,
        tokenizer: Tokenizer | None = None,
        num_steps: int | None = None,
    ):
        self.policy = policy
        self.root = policy
        self.model = policy.model
        self.write_site = pi05_write_site(policy, layers)
        self.unnormalizer = unnormalizer or IdentityUnnormalizer()
        self.tokenizer = tokenizer
        self.chunk_length = int(policy.config.chunk_size)
        self.num_decoding_steps = int(num_steps or policy.config.num_inference_steps)
        self.hidden_dim = int(self.model.paligemma_with_expert.gemma_expert.config.hidden_size)
        self.max_tokens = int(policy.config.tokenizer_max_length)
        policy.eval()

    @classmethod
    def from_pretrained(cls, checkpoint_dir: str | Path, tokenizer_path: str | Path | None = None,
                        layers: Sequence[int] = (PAPER_LAYER,), device: str = "cpu", dtype: str | None = None):
        """A user's fine-tuned checkpoint directory, offline (weights, config, postprocessor stats)."""
        from lerobot.policies.pi05.modeling_pi05 import PI05Policy

        kwargs = {"local_files_only": True}
        policy = PI05Policy.from_pretrained(str(checkpoint_dir), **kwargs)
        policy.to(device)
        tok = local_tokenizer(tokenizer_path) if tokenizer_path is not None else None
        return cls(policy, layers=layers, unnormalizer=load_unnormalizer(checkpoint_dir, policy.config), tokenizer=tok)

    # --- input -----------------------------------------------------------------------------------
    def _tokens(self, obs: Mapping[str, Any], instruction: str | None, batch_size: int, state) -> tuple:
        device = self.device
        given = pretokenised_language(obs, batch_size, self.max_tokens, device)
        if given is not None:
            return given
        if self.tokenizer is None:
            raise ValueError(f"observation has no {TOKENS_KEY!r} and the adapter has no tokenizer")
        if not instruction or not instruction.strip():
            raise ValueError("instruction is empty")
        import numpy as np

        bins = np.linspace(-1, 1, 256 + 1)[:-1]
        rows = []
        for b in range(batch_size):
            disc = np.digitize(state[b].detach().cpu().float().numpy(), bins=bins) - 1
            text = instruction.strip().replace("_", " ").replace("\n", " ")
            ids = list(self.tokenizer(f"Task: {text}, State: {' '.join(map(str, disc))};\nAction: "))
            if len(ids) > self.max_tokens:
                raise ValueError(f"instruction is {len(ids)} tokens, longer than the tokenizer limit {self.max_tokens}")
            rows.append(ids)
        tokens = torch.zeros(batch_size, self.max_tokens, dtype=torch.long)
        mask = torch.zeros(batch_size, self.max_tokens, dtype=torch.bool)
        for b, ids in enumerate(rows):
            tokens[b, : len(ids)] = torch.as_tensor(ids, dtype=torch.long)
            mask[b, : len(ids)] = True
        return tokens.to(device), mask.to(device)

    def build_batch(self, obs: Mapping[str, Any], instruction: str | None) -> dict[str, Any]:
        cfg = self.policy.config
        batch: dict[str, Any] = camera_images(obs, cfg.image_features, self.device)
        sizes = {v.shape[0] for v in batch.values()}
        if len(sizes) != 1:
            raise ValueError(f"camera images disagree on batch size: {sizes}")
        bsz = sizes.pop()
        state = None
        if TOKENS_KEY not in obs:
            if self.tokenizer is None:
                raise ValueError(f"observation has no {TOKENS_KEY!r} and the adapter has no tokenizer")
            state_feature = cfg.input_features.get("observation.state")
            state = require_tensor(obs, "observation.state", tuple(state_feature.shape) if state_feature else None)
        batch[TOKENS_KEY], batch[MASK_KEY] = self._tokens(obs, instruction, bsz, state)
        return batch

    # --- decoding --------------------------------------------------------------------------------
    def prepare(self, obs: Mapping[str, Any], instruction: str | None, noise: torch.Tensor | None = None) -> DecodeContext:
        batch = self.build_batch(obs, instruction)
        if noise is None:  # same order as sample_actions: noise first, from the global RNG
            model = self.model
            noise = model.sample_noise((batch[TOKENS_KEY].shape[0], model.config.chunk_size, model.config.max_action_dim),
                                       self.device)
        return self.context_from_batch(batch, noise)

    @torch.no_grad()
    def context_from_batch(self, batch: dict[str, Any], noise: torch.Tensor) -> DecodeContext:
        """The prefix (SigLIP + Gemma VLM over images and language) of a built batch, once, under
        no_grad: its KV cache is what every decode of this inference step reuses. Device work only
        (no host synchronisation), so it can be part of a captured CUDA graph."""
        from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d

        self.policy.eval()
        model = self.model
        images, img_masks = self.policy._preprocess_images(batch)
        tokens, masks = batch[TOKENS_KEY], batch[MASK_KEY]
        prefix_embs, prefix_pad_masks, prefix_att_masks = model.embed_prefix(images, img_masks, tokens, masks)
        att_2d = make_att_2d_masks(prefix_pad_masks, prefix_att_masks)
        position_ids = torch.cumsum(prefix_pad_masks, dim=1) - 1
        att_4d = prepare_attention_masks_4d(att_2d)
        model.paligemma_with_expert.paligemma.model.language_model.config._attn_implementation = "eager"
        _, past_key_values = model.paligemma_with_expert.forward(
            attention_mask=att_4d,
            position_ids=position_ids,
            past_key_values=None,
            inputs_embeds=[prefix_embs, None],
            use_cache=True,
        )
        return DecodeContext(batch=batch, noise=noise, prefix=(prefix_pad_masks, past_key_values))

    is_flow_matching = True

    def velocity(self, ctx: DecodeContext, x_t: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """Flow-matching velocity v(x_t, t | prefix) of one denoising step (padded action dim)."""
        prefix_pad_masks, past_key_values = ctx.prefix
        return self.model.denoise_step(
            prefix_pad_masks=prefix_pad_masks, past_key_values=past_key_values, x_t=x_t, timestep=timestep
        )

    def crop_actions(self, actions: torch.Tensor) -> torch.Tensor:
        return actions[:, :, : self.policy.config.output_features["action"].shape[0]]

    def decode_from(self, ctx: DecodeContext) -> torch.Tensor:
        from lerobot.policies.common.flow_matching import euler_integrate

        model = self.model
        prefix_pad_masks, past_key_values = ctx.prefix
        actions = euler_integrate(
            lambda x_t, t: model.denoise_step(
                prefix_pad_masks=prefix_pad_masks, past_key_values=past_key_values, x_t=x_t, timestep=t
            ),
            ctx.noise,
            self.num_decoding_steps,
            rtc_processor=model.rtc_processor,
            rtc_enabled=False,
        )
        action_dim = self.policy.config.output_features["action"].shape[0]
        return actions[:, :, :action_dim]
