"""Steering baselines of the paper (Sec. V-A "Baselines"), on the same frozen-policy adapters.

1. Bare switch: decode under ℓ_B, nothing else.
2. CPG (contrastive prompt guidance): v = v_A + w (v_B − v_A) on every denoising velocity of a
   flow-matching head (same x_t, same noise), or on the decoded chunk for a K = 1 head.
3. CAA (contrastive activation addition): d_L ∝ mean h_L(x_t, ℓ_B) − mean h_L(x_t, ℓ_A), computed
   online at the write site (mean over action tokens, decoding steps and site layers), unit-normed,
   injected as δ = α·d̂ under ℓ_B through the same write machinery (DeltaInjection) as Causeway.
4. Action-space steering: the same state-directed signal (u^p, u^⊥, u^r, gripper) and the same
   schedule gains, added as a Cartesian residual to every decoded action instead of being written
   into the representation.

Privileged references (placement, servos) are sim-only and live with the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import torch

from causeway_core.policies.base import DecodeContext, FrozenPolicy, check_finite_chunk
from causeway_core.write.objectives import GRIPPER, ROTATION, TRANSLATION
from causeway_core.write.site import DeltaInjection


def bare_switch(policy: FrozenPolicy, obs: Mapping[str, Any], instruction_b: str | None) -> torch.Tensor:
    """Baseline 1: the unmodified policy under the new instruction (unnormalised chunk)."""
    return policy.decode(obs, instruction_b)


# --- CPG ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CPGConfig:
    weight: float = 2.0  # w; w = 1 is the bare ℓ_B decode, w > 1 extrapolates away from ℓ_A


def cpg_decode(policy: FrozenPolicy, obs: Mapping[str, Any], instruction_a: str | None,
               instruction_b: str | None, config: CPGConfig = CPGConfig(),
               obs_a: Mapping[str, Any] | None = None) -> torch.Tensor:
    """Baseline 2: v_A + w (v_B − v_A) per denoising velocity (flow matching), else on the chunk.

    ``obs_a`` lets pre-tokenised callers pass the ℓ_A tokens (defaults to ``obs``).
    """
    w = float(config.weight)
    with torch.no_grad():
        ctx_b = policy.prepare(obs, instruction_b)
        ctx_a = policy.prepare(obs_a if obs_a is not None else obs, instruction_a)
        if getattr(policy, "is_flow_matching", False):
            ctx_a.noise = ctx_b.noise  # same x_1 for both branches
            x_t = ctx_b.noise
            steps = policy.num_decoding_steps
            dt = -1.0 / steps
            for step in range(steps):  # forward Euler from t = 1 to 0, as LeRobot's euler_integrate
                t = torch.tensor(1.0 + step * dt, dtype=torch.float32, device=x_t.device).expand(x_t.shape[0])
                v_a = policy.velocity(ctx_a, x_t, t)
                v_b = policy.velocity(ctx_b, x_t, t)
                x_t = x_t + dt * (v_a + w * (v_b - v_a))
            normalized = policy.crop_actions(x_t)
        else:
            if "seed" in ctx_a.extras:
                ctx_a.extras["seed"] = ctx_b.extras["seed"]
            chunk_a, chunk_b = policy.decode_from(ctx_a), policy.decode_from(ctx_b)
            normalized = chunk_a + w * (chunk_b - chunk_a)
        chunk = policy.unnormalize(normalized.float())
    check_finite_chunk(chunk, "CPG chunk")
    return chunk


# --- CAA ----------------------------------------------------------------------------------------
class SiteMeanCapture:
    """Forward hooks recording the mean hidden state of the site's action tokens per call."""

    def __init__(self, policy: FrozenPolicy):
        self.site = policy.write_site
        self.modules = policy.site_modules()
        self.means: list[torch.Tensor] = []
        self._handles = []

    def _hook(self, _module, _inputs, output):
        h = output[0] if isinstance(output, tuple) else output
        axis = self.site.token_axis % h.dim()
        n = self.site.num_action_tokens or h.shape[axis]
        tokens = h.narrow(axis, h.shape[axis] - n, n)
        reduce_dims = tuple(d for d in range(h.dim() - 1))  # batch and token axes
        self.means.append(tokens.float().mean(dim=reduce_dims).detach())

    def __enter__(self):
        try:
            for m in self.modules:
                self._handles.append(m.register_forward_hook(self._hook))
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        for h in self._handles:
            h.remove()
        self._handles.clear()

    def mean(self) -> torch.Tensor:
        if not self.means:
            raise RuntimeError("CAA: the write site was never called during decoding")
        return torch.stack(self.means).mean(dim=0)


@dataclass(frozen=True)
class CAAConfig:
    gain: float = 1.0  # α, in hidden-state units (the same scale as Causeway's channel gains)


def caa_direction(policy: FrozenPolicy, ctx_a: DecodeContext, ctx_b: DecodeContext) -> torch.Tensor:
    """d̂_L = unit(mean h_L(x, ℓ_B) − mean h_L(x, ℓ_A)), both from bare decodes of this step."""
    with torch.no_grad():
        with SiteMeanCapture(policy) as cap_b:
            policy.decode_from(ctx_b)
        with SiteMeanCapture(policy) as cap_a:
            policy.decode_from(ctx_a)
    d = cap_b.mean() - cap_a.mean()
    norm = float(d.norm())
    if not np.isfinite(norm) or norm == 0.0:
        raise FloatingPointError(f"CAA difference direction is zero or non-finite (‖d‖={norm})")
    return d / norm


def caa_decode(policy: FrozenPolicy, obs: Mapping[str, Any], instruction_a: str | None,
               instruction_b: str | None, config: CAAConfig = CAAConfig(),
               obs_a: Mapping[str, Any] | None = None) -> torch.Tensor:
    """Baseline 3: decode under ℓ_B with δ = α·d̂_L written at the Causeway site."""
    ctx_b = policy.prepare(obs, instruction_b)
    ctx_a = policy.prepare(obs_a if obs_a is not None else obs, instruction_a)
    if ctx_b.noise is not None:
        ctx_a.noise = ctx_b.noise
    if "seed" in ctx_b.extras:
        ctx_a.extras["seed"] = ctx_b.extras["seed"]
    delta = float(config.gain) * caa_direction(policy, ctx_a, ctx_b)
    with torch.no_grad(), DeltaInjection(policy.site_modules(), policy.write_site, delta):
        chunk = policy.unnormalize(policy.decode_from(ctx_b).float())
    check_finite_chunk(chunk, "CAA chunk")
    return chunk


# --- action-space residual ---------------------------------------------------------------------
@dataclass(frozen=True)
class ActionResidualGains:
    """Per-action residual magnitudes: position m/step, approach & roll rad/step, gripper closure/step."""

    position: float = 0.005
    approach: float = 0.02
    roll: float = 0.02
    gripper: float = 0.1


def action_residual(chunk: torch.Tensor, directions: Mapping[str, np.ndarray],
                    active_gains: Mapping[str, float], residual: ActionResidualGains = ActionResidualGains()
                    ) -> torch.Tensor:
    """Baseline 4: a_h ← a_h + residual on every action of the (unnormalised) chunk.

    ``directions``: unit world-frame vectors (position → u^p, approach → u^⊥, roll → sign(r)ẑ_w) as
    given to the write objectives; ``active_gains``: the schedule's channel gains for this step,
    used only as on/off × relative scale (gain / max gain) so the same schedule drives both methods.
    Gripper: opening = decreasing closure g, clipped to [0, 1].
    """
    if chunk.dim() != 3 or chunk.shape[-1] < 7:
        raise ValueError(f"chunk must be (B, H, >=7), got {tuple(chunk.shape)}")
    gains = {c: float(a) for c, a in active_gains.items() if float(a) != 0.0}
    if not gains:
        return chunk.clone()
    top = max(gains.values())
    out = chunk.clone()
    for channel, gain in gains.items():
        scale = getattr(residual, channel) * gain / top
        if channel == "gripper":
            out[..., GRIPPER] = (out[..., GRIPPER] - scale).clamp(0.0, 1.0)
            continue
        u = torch.as_tensor(np.asarray(directions[channel], dtype=float), dtype=out.dtype, device=out.device)
        if u.shape != (3,) or not torch.isfinite(u).all():
            raise ValueError(f"residual direction for {channel!r} must be a finite 3-vector")
        part = TRANSLATION if channel == "position" else ROTATION
        out[..., part] = out[..., part] + scale * u
    return out
