"""LeRobot SmolVLA adapter (flow matching, K = ``config.num_steps`` Euler steps; paper Sec. IV-A).

Write site (Eq. 6). SmolVLA's expert layers are not called as modules
(``SmolVLMWithExpertModel.forward`` reaches into their sub-modules), so the site is each chosen
expert layer's MLP, ``model.vlm_with_expert.lm_expert.layers[i].mlp``: the layer output is
``r + mlp(norm(r))`` with ``r`` the post-attention residual, so adding δ to the MLP output equals
h̃_L = h_L + 1_N δᵀ at that layer's output. The expert only ever sees the suffix, which holds
exactly the chunk_size action tokens (batch-first), so N = H. The expert MLP runs once per
denoising step (never during the prefix prefill, whose expert input is None): K calls per decode.

Decoding mirrors ``VLAFlowMatching.sample_actions`` (noise drawn first from the global RNG, prefix
prefill, then ``euler_integrate`` over ``denoise_step``), split so that the prefix (SigLIP-style
vision tower + connector + SmolVLM text layers over images, language and state) runs ONCE under
``no_grad`` in ``prepare`` and its KV cache is reused by every decode — the gradient pass (Eq. 7)
and the final decode (Eq. 16). ``denoise_step`` appends the suffix K/V to the cache in place and
crops it back; every step here gets a fresh ``DynamicCache`` holding copies of the prefix K/V, so
the context's cache is never mutated (not by δ-dependent suffix entries, not by a decode that
raised) and no gradient reaches the prefix. With δ = 0 (or no δ) the chunk equals
``SmolVLAPolicy.predict_action_chunk`` under the same global seed, bit for bit.

Language: SmolVLA reads ``observation.language.tokens`` / ``.attention_mask``. They come from obs
(pre-tokenised), else from the instruction through ``tokenizer`` — by default the policy's own
SmolVLM tokenizer (``model.vlm_with_expert.processor.tokenizer``, loaded from
``config.vlm_model_name`` — a local directory offline). The prompt is LeRobot's
(``NewLineTaskProcessorStep``: the task ending in "\\n"); a prompt longer than
``config.tokenizer_max_length`` is an error (LeRobot's preprocessor would silently truncate it).
Alternatively ``preprocess`` maps (obs, instruction) to the model batch, e.g. the checkpoint's own
LeRobot preprocessor pipeline (normalisation + tokenisation).

Tested offline in CI with LeRobot's real SmolVLAPolicy on a tiny SmolVLM directory written by
``causeway_core.policies.tiny.write_tiny_smolvlm_dir`` (tests/unit/policies/test_smolvla_adapter_write.py).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import torch

from causeway_core.policies.base import (
    LANGUAGE_MASK_KEY,
    LANGUAGE_TOKENS_KEY,
    ActionUnnormalizer,
    DecodeContext,
    FrozenPolicy,
    IdentityUnnormalizer,
    camera_images,
    pretokenised_language,
    require_tensor,
)
from causeway_core.write.site import WriteSite

TOKENS_KEY, MASK_KEY = LANGUAGE_TOKENS_KEY, LANGUAGE_MASK_KEY
STATE_KEY = "observation.state"
EXPERT_LAYERS = "model.vlm_with_expert.lm_expert.layers"

Tokenizer = Callable[[str], Sequence[int]]
Preprocess = Callable[[Mapping[str, Any], "str | None"], dict[str, Any]]


def smolvla_write_site(policy, layers: Sequence[int]) -> WriteSite:
    n = len(policy.model.vlm_with_expert.lm_expert.layers)
    if len(layers) == 0:
        raise ValueError("SmolVLA write site needs at least one expert layer")
    for i in layers:
        if not 0 <= i < n:
            raise ValueError(f"SmolVLA write site names expert layer {i}, but the expert has {n} layers")
    return WriteSite(
        layer_paths=tuple(f"{EXPERT_LAYERS}.{i}.mlp" for i in layers),
        token_axis=1,
        num_action_tokens=policy.config.chunk_size,
    )


def _fresh_cache(prefix_cache):
    """A new DynamicCache holding copies of the prefix K/V (``update`` on an empty layer concatenates
    onto an empty tensor), so ``denoise_step``'s in-place append + crop never touches ``prefix_cache``."""
    from transformers import DynamicCache

    cache = DynamicCache()
    for idx, layer in enumerate(prefix_cache.layers):
        cache.update(layer.keys, layer.values, idx)
    return cache


class SmolVLAFrozenPolicy(FrozenPolicy):
    """SmolVLA through LeRobot's SmolVLAPolicy, with the write at expert layer(s) ``layers``
    (default: the middle expert layer).

    tokenizer: callable str → token ids; None = the policy's own SmolVLM tokenizer. Ignored for an
        obs that carries ``observation.language.tokens``.
    preprocess: optional (obs, instruction) → model batch (images, state, language tokens), e.g.
        ``lambda obs, ins: pre({**obs, "task": ins})`` with LeRobot's preprocessor ``pre``.
    """

    is_flow_matching = True

    def __init__(
        self,
        policy,
        layers: Sequence[int] | None = None,
        unnormalizer: ActionUnnormalizer | None = None,
        tokenizer: Tokenizer | None = None,
        preprocess: Preprocess | None = None,
    ):
        cfg = policy.config
        if not cfg.use_cache:
            raise ValueError("SmolVLA adapter needs config.use_cache=True: decoding reuses the prefix KV cache "
                             "(LeRobot's cross-attention expert cannot denoise without it)")
        self.policy = policy
        self.root = policy
        self.model = policy.model
        n = len(self.model.vlm_with_expert.lm_expert.layers)
        chosen = tuple(layers) if layers is not None else (n // 2,)
        self.write_site = smolvla_write_site(policy, chosen)
        self.write_site.resolve(policy)
        self.unnormalizer = unnormalizer or IdentityUnnormalizer()
        self.preprocess = preprocess
        if tokenizer is None:
            vlm_tok = self.model.vlm_with_expert.processor.tokenizer
            tokenizer = lambda text: vlm_tok(text)["input_ids"]  # noqa: E731 (as TokenizerProcessorStep)
        self.tokenizer = tokenizer
        self.chunk_length = int(cfg.chunk_size)
        self.num_decoding_steps = int(cfg.num_steps)
        self.hidden_dim = int(self.model.vlm_with_expert.expert_hidden_size)
        self.max_tokens = int(cfg.tokenizer_max_length)
        self.action_dim = int(cfg.action_feature.shape[0])
        policy.eval()

    # --- input -----------------------------------------------------------------------------------
    def _tokens(self, obs: Mapping[str, Any], instruction: str | None, batch_size: int) -> tuple:
        device = self.device
        given = pretokenised_language(obs, batch_size, self.max_tokens, device)
        if given is not None:
            tokens = given[0]
            vocab = self.model.vlm_with_expert.get_vlm_model().text_model.get_input_embeddings().num_embeddings
            if tokens.numel() and (int(tokens.min()) < 0 or int(tokens.max()) >= vocab):
                raise ValueError(f"language token ids must lie in [0, {vocab}); got [{int(tokens.min())}, {int(tokens.max())}]")
            return given
        if instruction is None or not instruction.strip():
            raise ValueError(f"instruction is empty and the observation has no {TOKENS_KEY!r}")
        text = instruction if instruction.endswith("\n") else f"{instruction}\n"  # NewLineTaskProcessorStep
        ids = list(self.tokenizer(text))
        if not ids:
            raise ValueError(f"tokenizer returned no tokens for {instruction!r}")
        if len(ids) > self.max_tokens:
            raise ValueError(f"instruction is {len(ids)} tokens, longer than the tokenizer limit {self.max_tokens}")
        tokens = torch.as_tensor(ids, dtype=torch.long, device=device).unsqueeze(0).expand(batch_size, -1)
        return tokens.contiguous(), torch.ones_like(tokens, dtype=torch.bool)

    def build_batch(self, obs: Mapping[str, Any], instruction: str | None) -> dict[str, Any]:
        if self.preprocess is not None:
            batch = dict(self.preprocess(obs, instruction))
            missing = [k for k in (STATE_KEY, TOKENS_KEY, MASK_KEY) if k not in batch]
            if missing:
                raise ValueError(f"preprocess returned a batch without {missing}")
            return batch
        cfg = self.policy.config
        batch: dict[str, Any] = camera_images(obs, cfg.image_features, self.device)
        state_feature = cfg.input_features.get(STATE_KEY)
        # a copy: SmolVLA's ALOHA state adaptation edits the state tensor in place
        batch[STATE_KEY] = require_tensor(obs, STATE_KEY, tuple(state_feature.shape) if state_feature else None).to(
            self.device, torch.float32, copy=True)
        sizes = {v.shape[0] for v in batch.values()}
        if len(sizes) != 1:
            raise ValueError(f"observation entries disagree on batch size: {sizes}")
        batch[TOKENS_KEY], batch[MASK_KEY] = self._tokens(obs, instruction, sizes.pop())
        return batch

    # --- decoding --------------------------------------------------------------------------------
    @torch.no_grad()
    def prepare(self, obs: Mapping[str, Any], instruction: str | None, noise: torch.Tensor | None = None) -> DecodeContext:
        """Validate, build the batch, draw the noise x_1 and run the prefix once (no grad)."""
        from lerobot.policies.common.vla_utils import make_att_2d_masks

        self.policy.eval()
        model = self.model
        batch = self.policy._prepare_batch(self.build_batch(obs, instruction))
        images, img_masks = self.policy.prepare_images(batch)
        state = self.policy.prepare_state(batch)
        tokens, masks = batch[TOKENS_KEY], batch[MASK_KEY]
        bsize = state.shape[0]
        shape = (bsize, model.config.chunk_size, model.config.max_action_dim)
        if noise is None:  # same order as sample_actions: the noise is the first draw of the global RNG
            noise = model.sample_noise(shape, state.device)
        elif tuple(noise.shape) != shape:
            raise ValueError(f"noise has shape {tuple(noise.shape)}; expected {shape}")
        prefix_embs, prefix_pad_masks, prefix_att_masks = model.embed_prefix(images, img_masks, tokens, masks, state=state)
        att_2d = make_att_2d_masks(prefix_pad_masks, prefix_att_masks)
        position_ids = torch.cumsum(prefix_pad_masks, dim=1) - 1
        _, past_key_values = model.vlm_with_expert.forward(
            attention_mask=att_2d,
            position_ids=position_ids,
            past_key_values=None,
            inputs_embeds=[prefix_embs, None],
            use_cache=True,
        )
        return DecodeContext(batch=batch, noise=noise, prefix=(prefix_pad_masks, past_key_values))

    def velocity(self, ctx: DecodeContext, x_t: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """Flow-matching velocity v(x_t, t | prefix) of one denoising step (padded action dim)."""
        prefix_pad_masks, past_key_values = ctx.prefix
        return self.model.denoise_step(
            prefix_pad_masks=prefix_pad_masks, past_key_values=_fresh_cache(past_key_values), x_t=x_t, timestep=timestep
        )

    def crop_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """Padded flow-matching state → the policy's action chunk (as ``_get_action_chunk``)."""
        actions = actions[:, :, : self.action_dim]
        if self.policy.config.adapt_to_pi_aloha:
            actions = self.policy._pi_aloha_encode_actions(actions.clone())
        return actions

    def decode_from(self, ctx: DecodeContext) -> torch.Tensor:
        from lerobot.policies.common.flow_matching import euler_integrate

        actions = euler_integrate(
            lambda x_t, t: self.velocity(ctx, x_t, t),
            ctx.noise,
            self.num_decoding_steps,
            rtc_processor=self.model.rtc_processor,
            rtc_enabled=False,
        )
        return self.crop_actions(actions)
