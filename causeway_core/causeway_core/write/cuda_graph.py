"""CUDA-graph capture of a whole chunk computation (paper Sec. V-A "Inference cost").

A frozen VLA decode in eager PyTorch is bound by per-operator host overhead, not by the GPU: the
π0.5 action expert runs ~18 layers × K = 10 steps of small kernels, and the written step adds a
graph-kept decode, a batched backward and a second decode (``bench/README.md``). Capturing the
complete computation — prefix, K decoding steps, and for the write the vector-Jacobian products,
the composition of δ_t and the final decode — into one CUDA graph removes that overhead on both
sides, so the latency ratio is set by GPU work.

What capture needs from the captured function (``fn(**static_inputs) -> tensors``):

* no host synchronisation (``.item()``, ``bool(tensor)``, ``.cpu()``, …): the write's checks on
  gradient norms and chunk finiteness are done on the returned tensors after replay
  (:func:`causeway_core.write.engine.check_written`);
* no host→device copies: LeRobot builds small constant masks and timesteps with
  ``torch.tensor(python_list, device=cuda)`` on every call. :func:`cached_host_constants` makes
  such calls return one cached device tensor per distinct value, filled during warm-up, so the
  capture itself copies nothing;
* static inputs: every replay copies the new observation/noise/directions into the tensors the
  graph was captured with.

:func:`host_sync_guard` rehearses these rules on any device (CI runs it on CPU): it turns host
reads of tensor values and uncached constant creation into errors.
"""

from __future__ import annotations

import contextlib
from typing import Any, Callable, Iterator, Mapping

import torch

__all__ = ["CapturedChunk", "cached_host_constants", "host_sync_guard"]


def _hashable(data: Any):
    if isinstance(data, (bool, int, float)):
        return data
    if isinstance(data, (list, tuple)):
        items = tuple(_hashable(x) for x in data)
        return None if any(i is None for i in items) else ("seq", items)
    return None


class _ConstantCache:
    def __init__(self, strict: bool):
        self.strict = strict
        self.tensors: dict[tuple, torch.Tensor] = {}
        self.original = torch.tensor

    def __call__(self, data, *args, **kwargs):
        key_data = _hashable(data)
        if key_data is None or args:
            return self.original(data, *args, **kwargs)
        dtype, device = kwargs.get("dtype"), kwargs.get("device")
        key = (key_data, str(dtype), str(torch.device(device)) if device is not None else "cpu",
               bool(kwargs.get("requires_grad", False)))
        cached = self.tensors.get(key)
        if cached is None:
            if self.strict:
                raise RuntimeError(f"torch.tensor({data!r}) created a new tensor during capture (a host→device copy)")
            cached = self.tensors[key] = self.original(data, **kwargs)
        return cached


@contextlib.contextmanager
def cached_host_constants(cache: _ConstantCache | None = None) -> Iterator[_ConstantCache]:
    """Within the block, ``torch.tensor(python scalar or list, ...)`` returns one cached tensor per
    distinct (value, dtype, device). Used only while warming up and capturing; the cached tensors
    are constants of the captured graph (nothing in the decode path writes to them)."""
    cache = cache or _ConstantCache(strict=False)
    saved = torch.tensor
    torch.tensor = cache
    try:
        yield cache
    finally:
        torch.tensor = saved


_SYNCING = ("item", "tolist", "numpy", "cpu", "__bool__", "__float__", "__int__", "__index__")


@contextlib.contextmanager
def host_sync_guard(cache: _ConstantCache) -> Iterator[None]:
    """Rehearsal of capture rules: reading a tensor's value on the host, or a ``torch.tensor`` of a
    value not seen during warm-up (``cache``), raises. Conservative on CPU (it also flags reads of
    CPU tensors, which would not synchronise a GPU)."""
    saved = {name: torch.Tensor.__dict__.get(name) for name in _SYNCING}

    def forbid(name):
        def raiser(self, *args, **kwargs):
            raise RuntimeError(f"host synchronisation during capture: Tensor.{name}() on shape {tuple(self.shape)}")
        return raiser

    strict = _ConstantCache(strict=True)
    strict.tensors, strict.original = cache.tensors, cache.original
    for name in _SYNCING:
        setattr(torch.Tensor, name, forbid(name))
    try:
        with cached_host_constants(strict):
            yield
    finally:
        for name, value in saved.items():
            if value is None:
                delattr(torch.Tensor, name)
            else:
                setattr(torch.Tensor, name, value)


class CapturedChunk:
    """``fn`` captured once into a CUDA graph with static inputs; :meth:`replay` runs it again on new
    input values. ``fn(**inputs)`` must return a tensor or a (nested) dict/tuple of tensors; the
    returned objects are the graph's static outputs, overwritten by the next replay."""

    def __init__(self, fn: Callable[..., Any], inputs: Mapping[str, torch.Tensor], warmup: int = 2):
        devices = {v.device.type for v in inputs.values()}
        if devices != {"cuda"}:
            raise ValueError(f"CUDA-graph capture needs every input on a CUDA device, got {sorted(devices)}")
        self.inputs = {k: v.detach().clone() for k, v in inputs.items()}
        self.graph = torch.cuda.CUDAGraph()
        side = torch.cuda.Stream()
        side.wait_stream(torch.cuda.current_stream())
        with cached_host_constants() as self.constants:
            with torch.cuda.stream(side):  # warm-up off the default stream (as torch.cuda.graph asks)
                for _ in range(max(1, warmup)):
                    fn(**self.inputs)
            torch.cuda.current_stream().wait_stream(side)
            with torch.cuda.graph(self.graph):
                self.outputs = fn(**self.inputs)

    def replay(self, **inputs: torch.Tensor) -> Any:
        unknown = set(inputs) - set(self.inputs)
        if unknown:
            raise KeyError(f"captured chunk has no input(s) {sorted(unknown)}; inputs are {sorted(self.inputs)}")
        for key, value in inputs.items():
            static = self.inputs[key]
            if tuple(value.shape) != tuple(static.shape):
                raise ValueError(f"input {key!r} has shape {tuple(value.shape)}; the graph was captured with {tuple(static.shape)}")
            static.copy_(value, non_blocking=True)
        self.graph.replay()
        return self.outputs
