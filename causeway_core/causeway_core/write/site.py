"""Write site and the shared-δ injection (paper Sec. IV-A "Write location", Eq. 6).

A write site is one layer L, or a set of layers 𝓛, of a frozen policy's action stream, plus the
slice of action tokens at that layer. ``DeltaInjection`` adds the same δ ∈ ℝ^D to every one of the
N action tokens at every site layer, on every call of that layer — i.e. at every decoding step
k = 1..K (Eq. 6: h̃_L^(k) = h_L^(k) + 1_N δᵀ). Hooks are forward hooks on the layer modules and
are removed on every exit path.

Units: δ lives in the layer's hidden-state space (dimension D, the model's own units).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Iterator, Sequence

import torch
from torch import nn


@dataclass(frozen=True)
class WriteSite:
    """Where δ is written.

    layer_paths: dotted module paths under the policy root (e.g.
        ``"model.paligemma_with_expert.gemma_expert.model.layers.15"``); several paths = a
        multi-layer site 𝓛 sharing one δ.
    token_axis: axis of the token dimension in the layer output (1 for (B, T, D) batch-first
        transformers, 0 for ACT's sequence-first (T, B, D)). The hidden axis is always the last.
    num_action_tokens: N, the action tokens are the LAST N tokens along ``token_axis`` (None = all
        tokens of that output are action tokens).
    """

    layer_paths: tuple[str, ...]
    token_axis: int = 1
    num_action_tokens: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.layer_paths, str) or len(self.layer_paths) == 0:
            raise ValueError("WriteSite.layer_paths must be a non-empty tuple of module paths")
        if self.num_action_tokens is not None and self.num_action_tokens <= 0:
            raise ValueError(f"WriteSite.num_action_tokens must be positive, got {self.num_action_tokens}")

    def resolve(self, root: nn.Module) -> list[nn.Module]:
        """The site's layer modules under ``root``; a path that does not exist is a clear error."""
        modules = []
        for path in self.layer_paths:
            try:
                modules.append(root.get_submodule(path))
            except AttributeError as exc:
                raise ValueError(
                    f"write site layer {path!r} does not exist in {type(root).__name__}: {exc}"
                ) from exc
        return modules


def _add_delta(hidden: torch.Tensor, delta: torch.Tensor, site: WriteSite) -> torch.Tensor:
    """h̃ = h + 1_N δᵀ on the last N tokens along ``site.token_axis`` (Eq. 6). Not in place."""
    if hidden.shape[-1] != delta.shape[-1]:
        raise ValueError(
            f"write site hidden dimension {hidden.shape[-1]} does not match δ dimension {delta.shape[-1]}"
        )
    d = delta.to(hidden.dtype)
    axis = site.token_axis % hidden.dim()
    n_tokens = hidden.shape[axis]
    n = site.num_action_tokens
    if n is None or n == n_tokens:
        return hidden + d
    if n > n_tokens:
        raise ValueError(f"write site expects {n} action tokens but the layer output has {n_tokens}")
    head, tail = torch.split(hidden, [n_tokens - n, n], dim=axis)
    return torch.cat([head, tail + d], dim=axis)


class DeltaInjection:
    """Context manager: broadcast δ onto the site's action tokens on every layer call (Eq. 6).

    ``calls[i]`` counts how often layer i ran while installed (= K per decode for an iterative head,
    1 for a parallel head). A ``delta`` of None installs counting-only hooks (the bare policy).
    """

    def __init__(self, modules: Sequence[nn.Module], site: WriteSite, delta: torch.Tensor | None):
        if delta is not None and delta.dim() != 1:
            raise ValueError(f"δ must be a vector of shape (D,), got shape {tuple(delta.shape)}")
        self.modules = list(modules)
        self.site = site
        self.delta = delta
        self.calls = [0] * len(self.modules)
        self._handles: list[torch.utils.hooks.RemovableHandle] = []

    def _make_hook(self, index: int):
        def hook(_module, _inputs, output):
            self.calls[index] += 1
            if self.delta is None:
                return None
            if isinstance(output, torch.Tensor):
                return _add_delta(output, self.delta, self.site)
            if isinstance(output, tuple) and output and isinstance(output[0], torch.Tensor):
                return (_add_delta(output[0], self.delta, self.site), *output[1:])
            raise TypeError(f"write site layer returned {type(output).__name__}; expected a tensor")

        return hook

    def __enter__(self) -> "DeltaInjection":
        try:
            for i, module in enumerate(self.modules):
                self._handles.append(module.register_forward_hook(self._make_hook(i)))
        except BaseException:
            self.remove()
            raise
        return self

    def remove(self) -> None:
        for handle in self._handles:
            handle.remove()
        self._handles.clear()

    def __exit__(self, *exc) -> None:
        self.remove()


@contextlib.contextmanager
def frozen_parameters(module: nn.Module) -> Iterator[None]:
    """Set ``requires_grad=False`` on every parameter for the duration; restore exactly as found.

    With frozen parameters no ``.grad`` can accumulate and autograd records only the δ-dependent
    path, so the observation/VLM prefix carries no graph.
    """
    saved = [(p, p.requires_grad) for p in module.parameters()]
    try:
        for p, _ in saved:
            p.requires_grad_(False)
        yield
    finally:
        for p, flag in saved:
            p.requires_grad_(flag)
