"""Closed-loop rollouts and the bare instruction-switch protocol (paper Sec. III-A, Eq. 1; Sec. V-A).

From scratch: run ℓ_B from initial state i; success ρ_B = G_B holds at some step within the horizon.
Switch: run ℓ_A from initial state i, switch permanently to ℓ_B at policy step 30, step 60, or after
A completes ("done"), continue up to the horizon, and report whether G_B holds at some step after
the switch — one sample of ρ_{A→B}(s_τ), s_τ ~ p_A^π (Sec. V-A "Protocol and metric").

Only the BARE switch is implemented here (the instruction string is replaced; nothing else
changes). Controllers (Causeway, baselines) slot in through the same :class:`ChunkActor`
interface: ``act(obs, instruction) -> (H, 7)`` chunk of DESIGN.md §6 actions; the protocol executes
the first ``execute_steps`` of every chunk (10 Hz policy steps) and re-plans.

Protocol decisions (stated, fixed for all pairs, heads and timings):
  * at the switch step the current chunk is discarded and the actor is queried with ℓ_B at once;
  * the button predicate latches "pressed since reset" in SimWorld; at the switch it is cleared so
    that B = button counts only a press after the switch; the other predicates are state predicates
    and are evaluated after the switch only;
  * "done": A runs until G_A holds (checked every step) or ``a_max_steps``; if A never completes the
    trial still switches at ``a_max_steps`` and records ``a_completed = False``;
  * the horizon counts policy steps after the switch (``horizon_after_switch``); from scratch uses
    ``horizon_from_scratch`` steps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np

SWITCH_TIMINGS = ("30", "60", "done")


class ChunkActor(Protocol):
    """Anything that maps (raw sim observation, instruction) to an (H, 7) action chunk."""

    def act(self, obs: dict, instruction: str) -> np.ndarray: ...


@dataclass(frozen=True)
class ProtocolConfig:
    """Step budgets (policy steps, 0.1 s each) and the chunk execution length."""

    execute_steps: int = 8
    horizon_from_scratch: int = 200
    horizon_after_switch: int = 200
    a_max_steps: int = 200  # "done" timing: longest A may run before the switch is forced

    def __post_init__(self) -> None:
        for name in ("execute_steps", "horizon_from_scratch", "horizon_after_switch", "a_max_steps"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"ProtocolConfig.{name} must be >= 1, got {getattr(self, name)}")


@dataclass
class RolloutResult:
    task_a: str | None
    task_b: str
    timing: str | None  # None = from scratch
    init_index: int
    seed: int
    success: bool
    switched_at: int | None = None
    a_completed: bool | None = None
    steps: int = 0
    success_step: int | None = None
    ee_path: list[list[float]] = field(default_factory=list)  # TCP positions (m) per step

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _check_chunk(chunk: Any) -> np.ndarray:
    a = np.asarray(chunk, dtype=float)
    if a.ndim == 3 and a.shape[0] == 1:
        a = a[0]
    if a.ndim != 2 or a.shape[1] != 7 or a.shape[0] < 1:
        raise ValueError(f"actor returned a chunk of shape {a.shape}; expected (H, 7)")
    if not np.all(np.isfinite(a)):
        raise ValueError("actor returned non-finite actions")
    return a


class _Runner:
    """Executes chunks on a SimWorld with re-planning every ``execute_steps`` steps."""

    def __init__(self, world, actor: ChunkActor, cfg: ProtocolConfig, obs: dict):
        self.world, self.actor, self.cfg, self.obs = world, actor, cfg, obs
        self.queue: list[np.ndarray] = []
        self.step = 0
        self.ee_path: list[list[float]] = []

    def replan(self) -> None:
        self.queue = []

    def advance(self, instruction: str) -> dict:
        if not self.queue:
            chunk = _check_chunk(self.actor.act(self.obs, instruction))
            self.queue = list(chunk[: self.cfg.execute_steps])
        self.obs = self.world.step(self.queue.pop(0))
        self.step += 1
        self.ee_path.append([float(v) for v in self.obs["ee_position"]])
        return self.obs


def instruction_of(task: str) -> str:
    from causeway_core.tasks import load_task_library

    return load_task_library()[task].instruction


def run_from_scratch(world, actor: ChunkActor, task: str, init_index: int, seed: int,
                     cfg: ProtocolConfig = ProtocolConfig()) -> RolloutResult:
    """ρ_B sample: ℓ_B from the clean initial state (Sec. III-A)."""
    obs = world.reset(task, init_index=init_index, seed=seed)
    runner = _Runner(world, actor, cfg, obs)
    ell = instruction_of(task)
    success_step = None
    for _ in range(cfg.horizon_from_scratch):
        runner.advance(ell)
        if world.success(task):
            success_step = runner.step
            break
    return RolloutResult(task_a=None, task_b=task, timing=None, init_index=init_index, seed=seed,
                         success=success_step is not None, steps=runner.step, success_step=success_step,
                         ee_path=runner.ee_path)


def run_switch(world, actor: ChunkActor, task_a: str, task_b: str, timing: str, init_index: int, seed: int,
               cfg: ProtocolConfig = ProtocolConfig()) -> RolloutResult:
    """ρ_{A→B}(s_τ) sample: ℓ_A from initial state i, bare switch to ℓ_B at τ (Eq. 1, Sec. V-A)."""
    if timing not in SWITCH_TIMINGS:
        raise ValueError(f"timing must be one of {SWITCH_TIMINGS}, got {timing!r}")
    if task_a == task_b:
        raise ValueError(f"switch needs two different tasks, got {task_a!r} twice")
    obs = world.reset(task_a, init_index=init_index, seed=seed)
    runner = _Runner(world, actor, cfg, obs)
    ell_a, ell_b = instruction_of(task_a), instruction_of(task_b)
    a_completed = False
    if timing == "done":
        for _ in range(cfg.a_max_steps):
            runner.advance(ell_a)
            if world.success(task_a):
                a_completed = True
                break
    else:
        for _ in range(int(timing)):
            runner.advance(ell_a)
            a_completed = a_completed or world.success(task_a)
    switched_at = runner.step
    runner.replan()
    world.task = task_b  # SimWorld.success() default task; the predicate is named explicitly below
    world.button_pressed = False  # count only presses after the switch (module docstring)
    success_step = None
    for _ in range(cfg.horizon_after_switch):
        runner.advance(ell_b)
        if world.success(task_b):
            success_step = runner.step
            break
    return RolloutResult(task_a=task_a, task_b=task_b, timing=timing, init_index=init_index, seed=seed,
                         success=success_step is not None, switched_at=switched_at, a_completed=a_completed,
                         steps=runner.step, success_step=success_step, ee_path=runner.ee_path)
