"""The frozen-policy interface every adapter implements (paper Sec. IV-A, Eq. 7; Sec. V-A).

Decoding is split in two so the write engine can reuse the observation/VLM prefix:

    ctx = policy.prepare(obs, instruction)   # validates input, runs the prefix under no_grad,
                                             # fixes the noise of iterative heads
    a_n = policy.decode_from(ctx)            # the K decoding steps → normalised chunk (B, H, A)
    a   = policy.unnormalize(a_n)            # differentiable: the policy's own action stats

``decode(obs, instruction, delta=None)`` chains the three (optionally with δ written at the site)
and returns the unnormalised chunk. Every adapter exposes ``root`` (the nn.Module whose parameters
are the frozen weights and under which ``write_site`` paths resolve), ``write_site``,
``chunk_length`` (H), ``num_decoding_steps`` (K) and ``hidden_dim`` (D).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import torch
from torch import nn

from causeway_core.write.site import DeltaInjection, WriteSite


@dataclass
class DecodeContext:
    """Everything decoding needs that does not depend on δ (computed once per inference step)."""

    batch: dict[str, Any]
    noise: torch.Tensor | None = None
    prefix: Any = None  # adapter-specific, e.g. (prefix_pad_masks, past_key_values) for π0.5
    extras: dict[str, Any] = field(default_factory=dict)


class ActionUnnormalizer(abc.ABC):
    """Differentiable map from the policy's normalised action space to world-frame SI actions."""

    @abc.abstractmethod
    def __call__(self, normalized: torch.Tensor) -> torch.Tensor: ...


class IdentityUnnormalizer(ActionUnnormalizer):
    def __call__(self, normalized: torch.Tensor) -> torch.Tensor:
        return normalized


class LeRobotUnnormalizer(ActionUnnormalizer):
    """Wraps LeRobot's own ``UnnormalizerProcessorStep`` (the checkpoint's postprocessor stats).

    Uses the step's action transform (MEAN_STD / MIN_MAX / QUANTILES / QUANTILE10 exactly as LeRobot
    computes it) on a tensor, so gradients flow through it.
    """

    def __init__(self, step: Any):
        if not hasattr(step, "_normalize_action"):
            raise TypeError(f"{type(step).__name__} is not a LeRobot (un)normalizer step")
        self.step = step

    def __call__(self, normalized: torch.Tensor) -> torch.Tensor:
        return self.step._normalize_action(normalized, inverse=True)

    @classmethod
    def from_postprocessor(cls, postprocessor: Any) -> "LeRobotUnnormalizer":
        for step in getattr(postprocessor, "steps", []):
            if type(step).__name__ == "UnnormalizerProcessorStep":
                return cls(step)
        raise ValueError("postprocessor pipeline has no UnnormalizerProcessorStep for the action")


def call_unwrapped(fn: Callable, *args, **kwargs):
    """Call ``fn`` bypassing a ``@torch.no_grad()`` decorator (its ``__wrapped__``) with grad on."""
    target = getattr(fn, "__wrapped__", None)
    with torch.enable_grad():
        if target is None:
            return fn(*args, **kwargs)
        # Bound methods: functools.wraps keeps __wrapped__ on the function, not the bound method.
        self_obj = getattr(fn, "__self__", None)
        return target(self_obj, *args, **kwargs) if self_obj is not None else target(*args, **kwargs)


class FrozenPolicy(abc.ABC):
    """A frozen action policy with a representation write site (Sec. IV-A)."""

    root: nn.Module
    write_site: WriteSite
    unnormalizer: ActionUnnormalizer
    chunk_length: int
    num_decoding_steps: int
    hidden_dim: int  # D of the write site's hidden states

    @abc.abstractmethod
    def prepare(self, obs: Mapping[str, Any], instruction: str | None) -> DecodeContext:
        """Validate the observation, build the model batch, run the δ-independent prefix."""

    @abc.abstractmethod
    def decode_from(self, ctx: DecodeContext) -> torch.Tensor:
        """Run the K decoding steps from ``ctx``; normalised chunk (B, H, A). Grad mode as caller's."""

    def unnormalize(self, normalized: torch.Tensor) -> torch.Tensor:
        return self.unnormalizer(normalized)

    def site_modules(self) -> list[nn.Module]:
        return self.write_site.resolve(self.root)

    @property
    def device(self) -> torch.device:
        return next(self.root.parameters()).device

    def decode(
        self, obs: Mapping[str, Any], instruction: str | None, delta: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Unnormalised chunk (B, H, A) decoded by the frozen policy, δ written at the site if given."""
        ctx = self.prepare(obs, instruction)
        with torch.no_grad():
            if delta is None:
                out = self.decode_from(ctx)
            else:
                with DeltaInjection(self.site_modules(), self.write_site, delta.to(self.device)):
                    out = self.decode_from(ctx)
            chunk = self.unnormalize(out)
        check_finite_chunk(chunk)
        return chunk


def check_finite_chunk(chunk: torch.Tensor, what: str = "decoded chunk") -> None:
    if not torch.isfinite(chunk).all():
        bad = int((~torch.isfinite(chunk)).sum())
        raise FloatingPointError(f"{what} contains {bad} NaN/inf values; refusing to return it")


def require_tensor(obs: Mapping[str, Any], key: str, shape_tail: tuple[int, ...] | None = None) -> torch.Tensor:
    """obs[key] as a tensor with a batch axis; a missing or wrong-shaped entry is a clear error."""
    if not isinstance(obs, Mapping) or len(obs) == 0:
        raise ValueError("observation is empty")
    if key not in obs:
        raise ValueError(f"observation is missing {key!r} (has {sorted(obs)})")
    value = torch.as_tensor(obs[key])
    if shape_tail is not None:
        if value.dim() == len(shape_tail):
            value = value.unsqueeze(0)
        if tuple(value.shape[1:]) != tuple(shape_tail):
            raise ValueError(
                f"observation {key!r} has shape {tuple(value.shape)}; expected (B, {', '.join(map(str, shape_tail))})"
            )
    if value.is_floating_point() and not torch.isfinite(value).all():
        raise ValueError(f"observation {key!r} contains NaN/inf")
    return value




LANGUAGE_TOKENS_KEY = "observation.language.tokens"
LANGUAGE_MASK_KEY = "observation.language.attention_mask"


def pretokenised_language(obs: Mapping[str, Any], batch_size: int, max_tokens: int,
                          device: torch.device | str) -> tuple[torch.Tensor, torch.Tensor] | None:
    """(tokens, mask) of an observation that carries LeRobot's pre-tokenised instruction
    (``observation.language.tokens`` / ``.attention_mask``), checked against the batch and the
    tokenizer limit; None when it carries none (the adapter tokenises the instruction itself)."""
    if LANGUAGE_TOKENS_KEY not in obs:
        return None
    tokens = torch.as_tensor(obs[LANGUAGE_TOKENS_KEY])
    if tokens.dim() == 1:
        tokens = tokens.unsqueeze(0)
    mask = torch.as_tensor(obs.get(LANGUAGE_MASK_KEY, torch.ones_like(tokens, dtype=torch.bool)))
    if mask.dim() == 1:
        mask = mask.unsqueeze(0)
    if tokens.shape != mask.shape or tokens.shape[0] != batch_size:
        raise ValueError(f"language tokens {tuple(tokens.shape)} / mask {tuple(mask.shape)} do not match batch {batch_size}")
    if tokens.shape[1] > max_tokens:
        raise ValueError(f"instruction is {tokens.shape[1]} tokens, longer than the tokenizer limit {max_tokens}")
    return tokens.to(device=device, dtype=torch.long), mask.to(device=device, dtype=torch.bool)


def camera_images(obs: Mapping[str, Any], image_features: Mapping[str, Any], device) -> dict[str, torch.Tensor]:
    """The policy's camera images present in ``obs`` (float32 on ``device``, shapes checked against
    the policy's image features); at least one is required."""
    if not isinstance(obs, Mapping) or len(obs) == 0:
        raise ValueError("observation is empty")
    images = {key: require_tensor(obs, key, tuple(feature.shape)).to(device, torch.float32)
              for key, feature in image_features.items() if key in obs}
    if not images:
        raise ValueError(f"observation has none of the camera images {sorted(image_features)}")
    return images
