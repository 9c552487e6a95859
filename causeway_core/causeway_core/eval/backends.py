"""Execution backends: the same trial function on local processes or on Ray.

Both call :func:`execute` (context built once per worker process from the picklable
:class:`ContextSpec`, then :func:`causeway_core.eval.rollout.run_trial`) and hand each finished
trial back to the caller, which appends it to the results file at once (resumable). Trials are
independent and seeded from their spec, so the backend and the number of workers do not change
any number.

One trial = one core: every worker process runs torch (intra- and inter-op), OpenMP/BLAS and
Mesa's llvmpipe renderer on one thread (:data:`ONE_THREAD`), so N workers on N cores do not
oversubscribe the machine (MuJoCo's renders are bit-identical for any llvmpipe thread count).
Nothing here imports ROS: the harness runs on machines without rclpy.

* ``serial``  in this process (debugging, tests).
* ``local``   ``concurrent.futures.ProcessPoolExecutor`` with ``spawn`` workers (default).
* ``ray``     Ray tasks (``ray.init(address=...)``: ``None`` starts a local Ray on this machine,
              ``auto`` or ``ray://host:port`` joins a cluster), one CPU per task.
"""

from __future__ import annotations

import multiprocessing
import os
import time
import traceback
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from causeway_core.eval.context import ContextSpec, get_context
from causeway_core.eval.trials import TrialSpec

Sink = Callable[[TrialSpec, dict[str, Any]], None]
BACKENDS = ("serial", "local", "ray")


ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                     "NUMEXPR_NUM_THREADS", "LP_NUM_THREADS")}


def one_thread() -> None:
    """Pin this worker process to one thread (module docstring). The environment must be set
    before torch / the GL driver load; torch's own pools are set here as well."""
    os.environ.update(ONE_THREAD)
    import torch

    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # set before, or inter-op work already ran here: it can no longer change
        pass


class ContextError(RuntimeError):
    """The worker could not load the bundle or build the sim: no trial can run, the sweep stops."""


def _context(context_spec: ContextSpec):
    try:
        return get_context(context_spec)
    except Exception as exc:
        raise ContextError(f"cannot build the evaluation context (bundle {context_spec.bundle}, device "
                           f"{context_spec.device}): {type(exc).__name__}: {exc}") from None


def execute(context_spec: ContextSpec, trial: dict[str, Any]) -> dict[str, Any]:
    """Run one trial (spec as a dict) in this process; a trial's own exception becomes an
    ``error`` result (run again on resume); a context that cannot be built raises ContextError."""
    from causeway_core.eval.rollout import run_trial

    spec = TrialSpec.from_dict(trial)
    ctx = _context(context_spec)
    try:
        return run_trial(spec, ctx)
    except Exception as exc:  # a crashed trial is recorded, not silently dropped
        return {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}


def _worker_init(context_spec: ContextSpec) -> None:
    one_thread()
    try:
        get_context(context_spec)
    except Exception:  # reported by the first execute() as a ContextError (a failed initializer
        pass           # would only break the pool without saying why)


def _ray_execute(context_spec: ContextSpec, trial: dict[str, Any]) -> dict[str, Any]:
    one_thread()
    return execute(context_spec, trial)


def run_serial(context_spec: ContextSpec, specs: list[TrialSpec], sink: Sink) -> None:
    for s in specs:
        sink(s, execute(context_spec, s.to_dict()))


def run_local(context_spec: ContextSpec, specs: list[TrialSpec], sink: Sink, workers: int) -> None:
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(context_spec,))
    try:
        futures = {pool.submit(execute, context_spec, s.to_dict()): s for s in specs}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                sink(futures[f], f.result())
    except BaseException:  # ContextError, Ctrl-C: drop the queued trials instead of running them
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def run_ray(context_spec: ContextSpec, specs: list[TrialSpec], sink: Sink, workers: int,
            address: str | None) -> None:
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        kwargs: dict[str, Any] = {"address": address, "include_dashboard": False, "log_to_driver": False,
                                  "runtime_env": {"env_vars": dict(ONE_THREAD)}}
        if address is None:
            kwargs["num_cpus"] = workers
        ray.init(**kwargs)
    try:
        remote = ray.remote(num_cpus=1, max_retries=1)(_ray_execute)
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
    if backend != "serial" and workers > (os.cpu_count() or 1):
        warnings.warn(f"{workers} workers on {os.cpu_count()} cores: trials will share cores", stacklevel=2)
    workers = min(workers, len(specs))  # no idle worker pays the model load
    if backend == "serial":
        run_serial(context_spec, specs, sink)
    elif backend == "local":
        run_local(context_spec, specs, sink, workers)
    else:
        run_ray(context_spec, specs, sink, workers, address)
    return time.perf_counter() - t0
