"""Channel objectives on the decoded chunk (paper Sec. IV-A-1, Eq. 8-11, 13-14).

All objectives are taken in the policy's UNNORMALISED action space (world frame, SI units), on the
chunk sums of Eq. 8 over the horizon H:

    ā_xyz = Σ_h a_h[0:3]  (m),   ā_rot = Σ_h a_h[3:6]  (rad, rotation vector),   ā_g = Σ_h a_h[6]

    J^p = ⟨ā_xyz, u^p⟩            (Eq. 9)
    J^⊥ = ⟨ā_rot, u^⊥⟩            (Eq. 13)
    J^r = ⟨ā_rot, sign(r) ẑ_w⟩    (Eq. 14)
    J^g = −ā_g                    (paper's J^g = ā_g on the *opening*; our g is closure, so opening
                                   = decreasing g)

Channel names: "position", "approach", "roll", "gripper". The unit directions come from
``causeway_core.geometry.channel_directions`` (fields u_p, u_perp, u_roll).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
import torch

CHANNELS: tuple[str, ...] = ("position", "approach", "roll", "gripper")
TRANSLATION = slice(0, 3)
ROTATION = slice(3, 6)
GRIPPER = 6
ACTION_DIM = 7
_DIRECTED = {"position": TRANSLATION, "approach": ROTATION, "roll": ROTATION}


def directions_from_geometry(directions: Any) -> dict[str, np.ndarray]:
    """Map a ``geometry.ChannelDirections`` to objective directions per channel.

    position → u_p, approach → u_perp, roll → u_roll (= sign(r)·ẑ_w). The gripper channel has no
    direction (its objective is −ā_g).
    """
    return {
        "position": np.asarray(directions.u_p, dtype=float),
        "approach": np.asarray(directions.u_perp, dtype=float),
        "roll": np.asarray(directions.u_roll, dtype=float),
    }


def _check_chunk(actions: torch.Tensor) -> None:
    if actions.dim() != 3 or actions.shape[-1] < ACTION_DIM:
        raise ValueError(
            f"decoded chunk must have shape (B, H, >=7) in the [dx,dy,dz,drx,dry,drz,g] layout, "
            f"got {tuple(actions.shape)}"
        )


def chunk_sums(actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(ā_xyz (B,3), ā_rot (B,3), ā_g (B,)) of Eq. 8 for an unnormalised chunk (B, H, A)."""
    _check_chunk(actions)
    total = actions.sum(dim=1)
    return total[:, TRANSLATION], total[:, ROTATION], total[:, GRIPPER]


def objective_weights(channels: Sequence[str], directions: Mapping[str, np.ndarray | torch.Tensor]) -> np.ndarray:
    """W (C, 7) with J = W · Σ_h a_h (Eq. 9, 13, 14 and J^g): every channel objective is linear in
    the chunk sums of Eq. 8, so all C of them are one matrix-vector product on the device (no host
    round trip: the form a CUDA graph can capture, see :mod:`causeway_core.write.cuda_graph`).

    ``directions[c]`` is a unit 3-vector (world frame) for position/approach/roll; a zero or
    non-finite direction for a requested channel is an error naming it (the write could only
    produce a zero gradient there).
    """
    weights = np.zeros((len(channels), ACTION_DIM))
    for i, channel in enumerate(channels):
        if channel == "gripper":
            weights[i, GRIPPER] = -1.0
            continue
        if channel not in _DIRECTED:
            raise ValueError(f"unknown write channel {channel!r}; expected one of {CHANNELS}")
        if channel not in directions:
            raise ValueError(f"no direction given for write channel {channel!r}")
        u = directions[channel]
        u = u.detach().cpu().double().numpy() if torch.is_tensor(u) else np.asarray(u, dtype=float)
        if u.shape != (3,):
            raise ValueError(f"direction for channel {channel!r} must have shape (3,), got {tuple(u.shape)}")
        if not np.isfinite(u).all() or float(np.linalg.norm(u)) < 1e-9:
            raise ValueError(f"direction for channel {channel!r} is zero or non-finite: {u.tolist()}")
        weights[i, _DIRECTED[channel]] = u
    return weights


def weighted_objectives(actions: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """(J^c)_c = W · Σ_{b,h} a_{b,h} for an unnormalised chunk (B, H, A) and W (C, 7) on its device."""
    _check_chunk(actions)
    return weights.to(actions.dtype) @ actions.sum(dim=(0, 1))[:ACTION_DIM]


def channel_objectives(
    actions: torch.Tensor,
    channels: Sequence[str],
    directions: Mapping[str, np.ndarray | torch.Tensor],
) -> torch.Tensor:
    """Stack (J^c for c in channels) → shape (C,), each summed over the batch (see
    :func:`objective_weights` for the checks on ``directions``)."""
    _check_chunk(actions)
    weights = torch.as_tensor(objective_weights(channels, directions), dtype=actions.dtype)
    return weighted_objectives(actions, weights.to(actions.device))
