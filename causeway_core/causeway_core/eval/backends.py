"""Execution backends: the same trial function on local processes or on Ray.

Both call :func:`execute` (context built once per worker process from the picklable
:class:`ContextSpec`, then :func:`causeway_core.eval.rollout.run_trial`) and hand each finished
trial back to the caller, which appends it to the results file at once (resumable). Trials are
independent and seeded from their spec, so the backend and the number of workers do not change
any number.

* ``serial``  in this process (debugging, tests).
* ``local``   ``concurrent.futures.ProcessPoolExecutor`` with ``spawn`` workers (default).
* ``ray``     Ray tasks (``ray.init(address=...)``: ``None`` starts a local Ray on this machine,
              ``auto`` or ``ray://host:port`` joins a cluster), one CPU per task.
"""

from __future__ import annotations

import multiprocessing
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from causeway_core.eval.context import ContextSpec, get_context
from causeway_core.eval.trials import TrialSpec

Sink = Callable[[TrialSpec, dict[str, Any]], None]
BACKENDS = ("serial", "local", "ray")


def execute(context_spec: ContextSpec, trial: dict[str, Any]) -> dict[str, Any]:
    """Run one trial (spec as a dict) in this process; errors become an ``error`` result."""
    from causeway_core.eval.rollout import run_trial

    spec = TrialSpec.from_dict(trial)
    try:
        return run_trial(spec, get_context(context_spec))
    except Exception as exc:  # a crashed trial is recorded, not silently dropped
        return {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}


def _warm(context_spec: ContextSpec) -> None:
    get_context(context_spec)


def run_serial(context_spec: ContextSpec, specs: list[TrialSpec], sink: Sink) -> None:
    for s in specs:
        sink(s, execute(context_spec, s.to_dict()))


def run_local(context_spec: ContextSpec, specs: list[TrialSpec], sink: Sink, workers: int) -> None:
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_warm,
                             initargs=(context_spec,)) as pool:
        futures = {pool.submit(execute, context_spec, s.to_dict()): s for s in specs}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                sink(futures[f], f.result())


def run_ray(context_spec: ContextSpec, specs: list[TrialSpec], sink: Sink, workers: int,
            address: str | None) -> None:
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"address": address, "include_dashboard": False, "log_to_driver": False}
        if address is None:
            kwargs["num_cpus"] = workers
        ray.init(**kwargs)
    try:
        remote = ray.remote(num_cpus=1, max_retries=1)(execute)
        spec_ref = ray.put(context_spec)
        refs = {remote.remote(spec_ref, s.to_dict()): s for s in specs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                sink(refs[ref], ray.get(ref))
    finally:
        if started_here:
            ray.shutdown()


def run_trials(context_spec: ContextSpec, specs: Iterable[TrialSpec], sink: Sink, backend: str = "local",
               workers: int = 2, address: str | None = None) -> float:
    """Run ``specs`` on ``backend``; ``sink(spec, result)`` for each as it finishes. Returns wall s."""
    specs = list(specs)
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    t0 = time.perf_counter()
    if not specs:
        return 0.0
    if backend == "serial":
        run_serial(context_spec, specs, sink)
    elif backend == "local":
        run_local(context_spec, specs, sink, workers)
    else:
        run_ray(context_spec, specs, sink, workers, address)
    return time.perf_counter() - t0
