"""Composition of the write vector δ_t from per-channel directions (paper Eq. 16).

    δ_t = α_g ĝ^g                                  during release,
    δ_t = α_p ĝ^p + α_⊥ ĝ^⊥ + α_r(r) ĝ^r            otherwise.

The per-channel representation directions ĝ^c (Eq. 7, unit-norm gradients at δ = 0) come from
the write engine; which channels are active, and with which gains (the roll gain already tapered
by Eq. 15), comes from :mod:`causeway_core.schedule`. Channel names: ``"position"``,
``"approach"``, ``"roll"``, ``"gripper"``.

Pure arithmetic on whatever array type the directions are (numpy arrays or torch tensors): this
module imports neither torch nor anything else heavy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["CHANNELS", "check_gains", "compose_delta"]

#: The four write channels of Sec. IV-A, in a fixed order.
CHANNELS: tuple[str, ...] = ("position", "approach", "roll", "gripper")


def compose_delta(directions: Mapping[str, Any], gains: Mapping[str, float]) -> Any:
    """Eq. 16: ``δ_t = Σ_{c ∈ gains} gains[c] · directions[c]``.

    Only the channels named in ``gains`` contribute (the schedule leaves inactive ones out): the
    release case is ``gains == {"gripper": α_g}`` and the return case any subset of
    ``{"position", "approach", "roll"}`` (which case applies is the schedule's rule; a gain
    profile's ``hold_open`` option adds the gripper channel to the return). Raises ``ValueError``
    when ``gains`` is empty (the write is off: do not call), names an unknown channel, holds a
    negative or non-finite gain, or when a needed direction is missing or the directions' shapes
    differ.
    """
    gains = check_gains(gains)
    missing = [c for c in gains if c not in directions]
    if missing:
        raise ValueError(f"compose_delta: no direction given for active channel(s) {missing}")

    delta = None
    shape = None
    for channel in CHANNELS:
        if channel not in gains:
            continue
        gain = gains[channel]
        direction = directions[channel]
        this_shape = tuple(getattr(direction, "shape", ()))
        if shape is None:
            shape = this_shape
        elif this_shape != shape:
            raise ValueError(
                f"compose_delta: direction {channel!r} has shape {this_shape}, expected {shape}"
            )
        term = gain * direction
        delta = term if delta is None else delta + term
    return delta


def check_gains(gains: Mapping[str, float]) -> dict[str, float]:
    """The gains of Eq. 16 as floats, in :data:`CHANNELS` order; ``ValueError`` when empty (the write
    is off), naming an unknown channel, or holding a negative or non-finite gain."""
    if not gains:
        raise ValueError("compose_delta: no active channel in gains (the write is off)")
    unknown = [c for c in gains if c not in CHANNELS]
    if unknown:
        raise ValueError(f"compose_delta: unknown channel(s) {unknown}; expected names in {CHANNELS}")
    out = {}
    for channel in CHANNELS:
        if channel not in gains:
            continue
        gain = gains[channel]
        if isinstance(gain, bool):
            raise ValueError(f"compose_delta: gain for {channel!r} must be a number, got {gain!r}")
        gain = float(gain)
        if not math.isfinite(gain) or gain < 0.0:
            raise ValueError(f"compose_delta: gain for {channel!r} must be finite and >= 0, got {gain}")
        out[channel] = gain
    return out

