"""The representation write engine (paper Sec. IV-A, Eq. 6-11 and 16).

One inference step with the write active:

1. ``ctx = policy.prepare(obs, ℓ)`` — observation/VLM prefix once, under no_grad (KV cache reused).
2. δ = 0 ∈ ℝ^D with requires_grad; broadcast to the N action tokens at every site layer on every
   decoding step k = 1..K (Eq. 6), weights frozen; decode the COMPLETE chunk a(δ) (Eq. 7) keeping
   the graph — ONE forward pass for all channels.
3. Unnormalise a (policy stats, in-graph), take J^c on the chunk sums (Eq. 8-14).
4. ∇_δ J^c for all active channels from that one graph: batched vector-Jacobian products
   (``is_grads_batched``) or one backward per channel over the retained graph; normalise each
   (Eq. 11); NaN/inf/zero gradients are errors naming the channel.
5. δ_t = compose_delta(ĝ, gains) (Eq. 16); decode the final chunk from the shifted representation
   (no grad, same prefix cache, same noise).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

import numpy as np
import torch

from causeway_core.policies.base import FrozenPolicy, check_finite_chunk
from causeway_core.write.objectives import objective_weights, weighted_objectives
from causeway_core.write.site import DeltaInjection, frozen_parameters


@dataclass(frozen=True)
class WriteEngineConfig:
    """vjp: "batched" = one vmapped backward for all channels; "per_channel" = one backward per
    channel with retain_graph (same numbers; use if an op lacks a batching rule).
    min_grad_norm: a channel gradient with ‖∇_δ J^c‖ below this is treated as zero (error)."""

    vjp: Literal["batched", "per_channel"] = "batched"
    min_grad_norm: float = 1e-12


@dataclass
class WriteResult:
    chunk: torch.Tensor  # final unnormalised chunk (B, H, A), decoded with δ_t
    bare_chunk: torch.Tensor  # the δ = 0 chunk from the gradient pass (same noise), detached
    delta: torch.Tensor  # δ_t (D,), float32
    unit_gradients: dict[str, torch.Tensor]  # ĝ^c (D,), float32
    objectives: dict[str, float]  # J^c at δ = 0
    gradient_norms: dict[str, float]  # ‖∇_δ J^c‖ at δ = 0
    layer_calls: list[int]  # hook calls per site layer during the gradient pass (= K each)
    timings_s: dict[str, float] = field(default_factory=dict)


class WriteEngine:
    """Computes channel directions ĝ^c and decodes with δ_t for one frozen policy."""

    def __init__(self, policy: FrozenPolicy, config: WriteEngineConfig = WriteEngineConfig()):
        self.policy = policy
        self.config = config
        self.modules = policy.site_modules()  # resolves now: a nonexistent layer fails here
        self.hidden_dim = int(policy.hidden_dim)

    def direction_pass(self, ctx: Any, weights: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, list[int]]:
        """Eq. 7: ∇_δ J^c at δ = 0 for the C objectives ``weights`` (C, 7) (see
        :func:`~causeway_core.write.objectives.objective_weights`) from ONE graph-kept decode of the
        complete chunk. Returns (gradients (C, D) float32, J (C,), the δ = 0 chunk, layer calls).

        No host synchronisation (capturable in a CUDA graph); the caller checks the results
        (:func:`check_written`)."""
        policy = self.policy
        delta = torch.zeros(self.hidden_dim, device=policy.device, dtype=torch.float32, requires_grad=True)
        with frozen_parameters(policy.root), torch.enable_grad():
            injection = DeltaInjection(self.modules, policy.write_site, delta)
            with injection:
                normalized = policy.decode_from(ctx)
            actions = policy.unnormalize(normalized.float())
            objectives = weighted_objectives(actions, weights)
            n = int(weights.shape[0])
            if self.config.vjp == "batched" and n > 1:
                basis = torch.eye(n, device=objectives.device, dtype=objectives.dtype)
                (grads,) = torch.autograd.grad(objectives, delta, grad_outputs=basis, is_grads_batched=True,
                                               allow_unused=True, materialize_grads=True)
            else:
                rows = []
                for i in range(n):
                    (g,) = torch.autograd.grad(objectives[i], delta, retain_graph=i < n - 1,
                                               allow_unused=True, materialize_grads=True)
                    rows.append(g)
                grads = torch.stack(rows)
        return grads.float(), objectives.detach(), actions.detach(), list(injection.calls)

    def channel_gradients(
        self,
        ctx: Any,
        channels: tuple[str, ...],
        directions: Mapping[str, np.ndarray],
    ) -> tuple[dict[str, torch.Tensor], dict[str, float], dict[str, float], torch.Tensor, list[int]]:
        """ĝ^c for ``channels`` from one decode with the graph kept (Eq. 7, 11)."""
        weights = torch.as_tensor(objective_weights(channels, directions), dtype=torch.float32, device=self.policy.device)
        grads, objectives, actions, calls = self.direction_pass(ctx, weights)
        check_layer_calls(calls)
        check_finite_chunk(actions, "decoded chunk (gradient pass)")
        norms = check_gradient_norms(grads.norm(dim=1), channels, self.config.min_grad_norm)
        units = {c: grads[i] / norms[c] for i, c in enumerate(channels)}
        values = {c: float(objectives[i]) for i, c in enumerate(channels)}
        return units, values, norms, actions, calls

    def written_chunk(self, ctx: Any, weights: torch.Tensor, gains: torch.Tensor) -> dict[str, Any]:
        """One written inference step as device tensors only (Eq. 7, 11, 16, 6): directions at δ = 0,
        ĝ^c = ∇J^c/‖∇J^c‖, δ_t = Σ_c gains[c] ĝ^c, final chunk decoded with δ_t. ``gains`` (C,) are
        already the schedule's (and :func:`~causeway_core.write.composition.check_gains`-checked).

        The same arithmetic as :meth:`step`, with no host synchronisation, so the whole step can be
        captured in one CUDA graph (:class:`~causeway_core.write.cuda_graph.CapturedChunk`); check
        the result with :func:`check_written`. ``layer_calls`` is the host-side count of the run
        (or of the capture: a replay repeats the captured calls)."""
        grads, objectives, bare, calls = self.direction_pass(ctx, weights)
        norms = grads.norm(dim=1)
        units = grads / norms[:, None]
        delta = gains.to(units.dtype) @ units
        chunk = self.shifted_chunk(ctx, delta)
        return {"chunk": chunk, "bare_chunk": bare, "delta": delta, "unit_gradients": units,
                "gradient_norms": norms, "objectives": objectives, "layer_calls": calls}

    def step(
        self,
        obs: Mapping[str, Any],
        instruction: str | None,
        directions: Mapping[str, np.ndarray],
        gains: Mapping[str, float],
    ) -> WriteResult:
        """One written inference step: directions at δ = 0, then decode with δ_t (Eq. 16)."""
        from causeway_core.write.composition import compose_delta

        active = tuple(c for c, a in gains.items() if float(a) != 0.0)
        if not active:
            raise ValueError("write step called with no active channel (all gains zero or empty)")
        t0 = time.perf_counter()
        ctx = self.policy.prepare(obs, instruction)
        t1 = time.perf_counter()
        units, values, norms, bare, calls = self.channel_gradients(ctx, active, directions)
        t2 = time.perf_counter()
        delta_t = compose_delta(units, {c: float(gains[c]) for c in active})
        delta_t = torch.as_tensor(delta_t, dtype=torch.float32, device=self.policy.device)
        chunk = self.decode_with_delta(ctx, delta_t)
        t3 = time.perf_counter()
        return WriteResult(
            chunk=chunk,
            bare_chunk=bare,
            delta=delta_t,
            unit_gradients=units,
            objectives=values,
            gradient_norms=norms,
            layer_calls=calls,
            timings_s={"prefix": t1 - t0, "gradients": t2 - t1, "final_decode": t3 - t2},
        )

    def shifted_chunk(self, ctx: Any, delta: torch.Tensor) -> torch.Tensor:
        """The unnormalised chunk decoded from the shifted representation (Eq. 6 with ``delta``), no
        grad, no host synchronisation (capturable in a CUDA graph); unchecked."""
        with torch.no_grad(), DeltaInjection(self.modules, self.policy.write_site, delta):
            return self.policy.unnormalize(self.policy.decode_from(ctx).float())

    def decode_with_delta(self, ctx: Any, delta: torch.Tensor) -> torch.Tensor:
        """Final chunk from the shifted representation (Eq. 6 with δ_t), unnormalised, checked."""
        if not torch.isfinite(delta).all():
            raise FloatingPointError("composed δ_t contains NaN/inf")
        chunk = self.shifted_chunk(ctx, delta)
        check_finite_chunk(chunk, "decoded chunk (with δ_t)")
        return chunk


def check_layer_calls(calls: list[int]) -> None:
    if any(c == 0 for c in calls):
        raise RuntimeError(
            f"write site layers were not called during decoding (calls {calls}); "
            "δ never reached the action tokens"
        )


def check_gradient_norms(norms: torch.Tensor, channels: tuple[str, ...], min_norm: float) -> dict[str, float]:
    """‖∇_δ J^c‖ per channel as floats; NaN/inf or (near-)zero gradients are errors naming the channel."""
    out = {}
    for channel, norm in zip(channels, norms.tolist()):
        if not math.isfinite(norm):
            raise FloatingPointError(f"gradient of channel {channel!r} is NaN/inf")
        if norm < min_norm:
            raise FloatingPointError(
                f"gradient of channel {channel!r} is zero (‖∇δ J‖={norm:.3g}); the write cannot steer it"
            )
        out[channel] = norm
    return out


def check_written(outputs: Mapping[str, Any], channels: tuple[str, ...],
                  min_grad_norm: float = WriteEngineConfig.min_grad_norm) -> dict[str, float]:
    """The checks :meth:`WriteEngine.step` makes, on the tensors of :meth:`WriteEngine.written_chunk`
    (after a CUDA-graph replay): site layers called, finite chunks, usable gradients, finite δ_t."""
    check_layer_calls(outputs["layer_calls"])
    check_finite_chunk(outputs["bare_chunk"], "decoded chunk (gradient pass)")
    norms = check_gradient_norms(outputs["gradient_norms"], channels, min_grad_norm)
    if not torch.isfinite(outputs["delta"]).all():
        raise FloatingPointError("composed δ_t contains NaN/inf")
    check_finite_chunk(outputs["chunk"], "decoded chunk (with δ_t)")
    return norms

