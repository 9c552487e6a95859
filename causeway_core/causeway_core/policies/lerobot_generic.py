"""Generic adapter: any LeRobot ``PreTrainedPolicy`` whose write site is a list of nn.Modules.

Decoding calls the policy's own ``predict_action_chunk`` (its ``@torch.no_grad`` bypassed through
``__wrapped__`` under ``enable_grad``), so the chunk is exactly what the policy produces. With the
weights frozen (``frozen_parameters``), autograd records only the δ-dependent part of that call;
the observation encoder carries no graph. Stochastic decoders (flow matching, diffusion) get the
same noise on every decode of one context: ``prepare`` draws a seed, ``decode_from`` replays the
global RNG from it.

This is also the adapter for the project's own sim heads (parallel, flow-matching, diffusion): give
the module paths of their action-stream layers and K. Paper: Sec. IV-A (write location, Eq. 6-7).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import torch

from causeway_core.policies.base import (
    ActionUnnormalizer,
    DecodeContext,
    FrozenPolicy,
    IdentityUnnormalizer,
    call_unwrapped,
    require_tensor,
)
from causeway_core.write.site import WriteSite

Preprocess = Callable[[Mapping[str, Any], "str | None"], dict[str, Any]]


class LeRobotChunkPolicy(FrozenPolicy):
    """A LeRobot policy decoded through ``predict_action_chunk``.

    policy: the PreTrainedPolicy (kept in eval mode; weights never modified).
    write_site: layer paths relative to ``policy`` itself.
    hidden_dim: D at the site. num_decoding_steps: K (1 for a parallel head).
    preprocess: optional (obs, instruction) → model batch (e.g. the checkpoint's preprocessor
        pipeline); without it ``obs`` must already hold every ``config.input_features`` key with its
        declared shape, and the instruction goes to ``batch["task"]``.
    """

    def __init__(
        self,
        policy: torch.nn.Module,
        write_site: WriteSite,
        hidden_dim: int,
        num_decoding_steps: int,
        unnormalizer: ActionUnnormalizer | None = None,
        chunk_length: int | None = None,
        preprocess: Preprocess | None = None,
        encode: Callable[[dict[str, Any]], Any] | None = None,
        decode_context: Callable[[Any], torch.Tensor] | None = None,
        velocity: Callable[[Any, torch.Tensor, torch.Tensor], torch.Tensor] | None = None,
    ):
        if (encode is None) != (decode_context is None):
            raise ValueError("encode and decode_context come together (the two halves of predict_action_chunk)")
        if velocity is not None and encode is None:
            raise ValueError("a velocity field needs encode/decode_context (it is evaluated on the encoded context)")
        if num_decoding_steps < 1:
            raise ValueError(f"num_decoding_steps must be >= 1, got {num_decoding_steps}")
        self.policy = policy
        self.root = policy
        self.write_site = write_site
        self.hidden_dim = int(hidden_dim)
        self.num_decoding_steps = int(num_decoding_steps)
        self.unnormalizer = unnormalizer or IdentityUnnormalizer()
        self.chunk_length = int(chunk_length or policy.config.chunk_size)
        self.preprocess = preprocess
        self.encode, self.decode_context, self._velocity = encode, decode_context, velocity
        self.is_flow_matching = velocity is not None
        write_site.resolve(policy)  # a nonexistent layer fails at construction
        policy.eval()

    def build_batch(self, obs: Mapping[str, Any], instruction: str | None) -> dict[str, Any]:
        if self.preprocess is not None:
            return dict(self.preprocess(obs, instruction))
        if not isinstance(obs, Mapping) or len(obs) == 0:
            raise ValueError("observation is empty")
        device = self.device
        batch: dict[str, Any] = {}
        for key, feature in self.policy.config.input_features.items():
            batch[key] = require_tensor(obs, key, tuple(feature.shape)).to(device=device, dtype=torch.float32)
        sizes = {v.shape[0] for v in batch.values()}
        if len(sizes) != 1:
            raise ValueError(f"observation entries disagree on batch size: {sizes}")
        if instruction is not None:
            batch["task"] = [instruction] * sizes.pop()
        return batch

    def prepare(self, obs: Mapping[str, Any], instruction: str | None) -> DecodeContext:
        batch = self.build_batch(obs, instruction)
        seed = int(torch.randint(0, 2**62, (1,)).item())
        prefix = noise = None
        if self.encode is not None:
            self.policy.eval()
            with torch.no_grad():
                prefix = self.encode(batch)
        if self.is_flow_matching:  # the x_1 that decode_from's replayed RNG draws first
            devices = [self.device] if self.device.type == "cuda" else []
            with torch.random.fork_rng(devices=devices):
                torch.manual_seed(seed)
                shape = (prefix.shape[0], self.chunk_length, self.policy.config.output_features["action"].shape[0])
                noise = torch.randn(shape, device=prefix.device, dtype=prefix.dtype)
        return DecodeContext(batch=batch, noise=noise, prefix=prefix, extras={"seed": seed})

    def velocity(self, ctx: DecodeContext, x_t: torch.Tensor, timestep: torch.Tensor) -> torch.Tensor:
        """v(x_t, t | context) of one Euler step (flow-matching policies only)."""
        if self._velocity is None:
            raise TypeError(f"{type(self.policy).__name__} was wrapped without a velocity field")
        return self._velocity(ctx.prefix, x_t, timestep)

    def crop_actions(self, actions: torch.Tensor) -> torch.Tensor:
        return actions

    def decode_from(self, ctx: DecodeContext) -> torch.Tensor:
        self.policy.eval()
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(ctx.extras["seed"])
            if hasattr(self.policy, "reset"):
                self.policy.reset()
            if ctx.prefix is not None:
                chunk = self.decode_context(ctx.prefix)
            elif torch.is_grad_enabled():
                chunk = call_unwrapped(self.policy.predict_action_chunk, ctx.batch)
            else:
                chunk = self.policy.predict_action_chunk(ctx.batch)
        if chunk.dim() != 3 or chunk.shape[1] != self.chunk_length:
            raise ValueError(f"policy returned chunk of shape {tuple(chunk.shape)}; expected (B, {self.chunk_length}, A)")
        return chunk
