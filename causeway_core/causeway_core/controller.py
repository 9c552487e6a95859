"""The one Causeway controller: what the ROS policy node and the evaluation harness both run.

DESIGN.md §5, one control step:

    observation → FK (Pinocchio) → ξ^B → schedule (Sec. IV-B) → decode the chunk with δ_t when the
    write is active (Sec. IV-A, Eq. 16) → chunk of EE deltas → IK → joint targets → (caller: the
    safety envelope) → arm

Two clocks:

* :meth:`CausewayController.observe` runs at the control rate (10 Hz, once per executed action):
  FK, the gripper state and one schedule step. Cheap; on the ROS node's control thread.
* :meth:`CausewayController.plan` runs once per inference step (every ``n_action_steps`` actions,
  and at once after a new instruction): decodes a chunk with the current schedule decision. Slow;
  on the node's inference thread. It never changes schedule state, so both may run concurrently.

:meth:`CausewayController.joint_target` turns one action of the chunk into joint targets by IK
from the *measured* joints (closed loop per action).

The controller issues no command itself and never bypasses the policy: with the write off it
returns the policy's own chunk; with the write on, the chunk the policy decodes from the shifted
representation. If the write fails (NaN or zero gradient, say), the plan falls back to the bare
chunk and says why; if the policy's chunk itself is non-finite, :class:`PlanError` is raised and
the caller holds.

Reproducible decoding: iterative heads (flow matching, diffusion; Sec. V-A) start every chunk from
noise. ``plan(obs, seed=...)`` draws that noise from torch's RNG re-seeded with ``seed`` for this
one decode (the global RNG is restored afterwards), so a chunk is a function of (observation,
instruction, schedule decision, seed). The ROS node passes ``chunk_seed(noise_seed, n)`` with n =
chunks decoded since the instruction, which ``causeway replay --policy`` reproduces offline.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from causeway_core.config import BasinConfig, GainProfile, ScheduleConfig
from causeway_core.geometry import channel_directions
from causeway_core.observation import CAMERAS, RobotObservation, policy_inputs
from causeway_core.reentry import ReentryLibrary
from causeway_core.schedule import EngagementSchedule, Phase, ScheduleStep
from causeway_core.state import GripperState, gripper_state, object_centric_state, task_reference
from causeway_core.tasks import TaskLibrary, TaskSpec

Method = Literal["bare", "causeway"]


def chunk_seed(base: int, chunk_number: int) -> int:
    """Noise seed of the ``chunk_number``-th chunk (0-based) after an instruction, for ``base``.

    A fixed integer mix (not Python's salted ``hash``): the same in every process and run."""
    if chunk_number < 0:
        raise ValueError(f"chunk_number must be >= 0, got {chunk_number}")
    x = (int(base) * 0x9E3779B97F4A7C15 + int(chunk_number) * 0xBF58476D1CE4E5B9 + 0x94D049BB133111EB)
    x &= (1 << 64) - 1
    x ^= x >> 31
    x = (x * 0xD6E8FEB86659FD93) & ((1 << 64) - 1)
    return int(x >> 2)  # 62 bits: torch.manual_seed accepts it on every device


class PlanError(RuntimeError):
    """The policy produced no usable chunk (the caller must hold position)."""


@dataclass(frozen=True)
class ControllerConfig:
    """method: "causeway" engages the write after a switch when the hand is outside S_B(g);
    "bare" never does (the bare-switch baseline). n_action_steps: actions executed per chunk before
    the next inference (the loaders pass the bundle's, :func:`causeway_core.bundle.resolve_n_action_steps`).
    control_dt: seconds per action (10 Hz)."""

    method: Method = "causeway"
    n_action_steps: int = 8
    control_dt: float = 0.1
    cameras: tuple[str, ...] = CAMERAS

    def __post_init__(self) -> None:
        if self.method not in ("bare", "causeway"):
            raise ValueError(f"method must be 'bare' or 'causeway', got {self.method!r}")
        if self.n_action_steps < 1:
            raise ValueError("n_action_steps must be >= 1")
        if not self.control_dt > 0:
            raise ValueError("control_dt must be > 0")


@dataclass(frozen=True)
class InstructionUpdate:
    """Result of a new instruction: the matched task (None: unknown → bare) and the engagement."""

    text: str
    task: TaskSpec | None
    engaged: bool  # a write schedule exists for this switch
    reason: str


@dataclass(frozen=True)
class Plan:
    """One decoded chunk and why it looks the way it does.

    chunk (H, 7) world-frame EE deltas + closure command, decoded by the policy; obs_stamp: stamp
    of the observation it was decoded from; mode: "bare" or "causeway" (the write shaped it);
    schedule: the schedule decision used (None before any instruction); write_norm ‖δ_t‖;
    gains: the active channel gains; latency_s: decode wall time; fallback: why a planned write
    was not applied (None if it was, or none was planned).
    """

    chunk: np.ndarray
    obs_stamp: float
    mode: str
    schedule: ScheduleStep | None
    write_norm: float
    gains: dict[str, float]
    latency_s: float
    instruction: str | None
    fallback: str | None = None


@dataclass
class _Switch:
    """State of the current instruction (replaced atomically on a new instruction)."""

    text: str
    task: TaskSpec | None
    schedule: EngagementSchedule | None
    last_step: ScheduleStep | None = None
    serial: int = 0


class CausewayController:
    """Frozen policy + Causeway write + schedule + kinematics, for one robot.

    policy: a :class:`causeway_core.policies.base.FrozenPolicy`; kinematics: an
    ``XArm6Kinematics`` (FK/IK on the URDF ``tcp`` frame); library: the task library;
    reentry: T* and S_B(g) per task (from the policy's demonstrations); gains: the architecture's
    gain profile; schedule_config / basin_config: thresholds.
    """

    def __init__(
        self,
        policy,
        kinematics,
        library: TaskLibrary,
        reentry: ReentryLibrary,
        gains: GainProfile,
        schedule_config: ScheduleConfig,
        basin_config: BasinConfig,
        config: ControllerConfig = ControllerConfig(),
        write_engine=None,
    ):
        self.policy = policy
        self.kinematics = kinematics
        self.library = library
        self.reentry = reentry
        self.gains = gains
        self.schedule_config = schedule_config
        self.basin_config = basin_config
        self.config = config
        if write_engine is None and config.method == "causeway":
            from causeway_core.write.engine import WriteEngine

            write_engine = WriteEngine(policy)
        self.write_engine = write_engine
        self._lock = threading.Lock()
        self._switch: _Switch | None = None
        self._serial = 0
        self._gripper_command = 0.0
        self._previous_closure: float | None = None

    # ------------------------------------------------------------------ instructions

    @property
    def instruction(self) -> str | None:
        s = self._switch
        return None if s is None else s.text

    @property
    def task(self) -> TaskSpec | None:
        s = self._switch
        return None if s is None else s.task

    def instruct(self, text: str) -> InstructionUpdate:
        """A new instruction (permanent switch, Sec. III-A). Unknown text runs bare."""
        if not isinstance(text, str):
            raise TypeError("instruction must be a string")
        task = self.library.match(text)  # raises ValueError for over-long text
        schedule = None
        if task is None:
            reason = "unknown instruction: running the bare policy"
        elif self.config.method != "causeway":
            reason = f"method {self.config.method!r}: running the bare policy"
        elif task.name not in self.reentry:
            reason = f"no re-entry data for task {task.name!r}: running the bare policy"
        else:
            entry = self.reentry[task.name]
            schedule = EngagementSchedule(task, entry.targets, self.gains, self.schedule_config, entry.basin)
            reason = "schedule armed: the first step decides bare (inside S_B(g)) or write"
        with self._lock:
            self._serial += 1
            self._switch = _Switch(text=text, task=task, schedule=schedule, serial=self._serial)
        return InstructionUpdate(text, task, schedule is not None, reason)

    # ------------------------------------------------------------------ control-rate step

    def gripper(self, obs: RobotObservation) -> GripperState:
        p, _ = self.kinematics.fk(obs.joint_positions)
        return gripper_state(
            obs.gripper_closure,
            self._gripper_command,
            self.basin_config.gripper,
            previous_closure=self._previous_closure,
            tcp_position=p,
            object_positions=obs.object_positions,
        )

    def observe(self, obs: RobotObservation) -> ScheduleStep | None:
        """One control step: FK, gripper state, one schedule step (Sec. IV-B). Returns the decision."""
        with self._lock:
            switch = self._switch
            p, R = self.kinematics.fk(obs.joint_positions)
            g = self.gripper(obs)
            self._previous_closure = obs.gripper_closure
            if switch is None or switch.schedule is None:
                return None
            step = switch.schedule.step(p, R, g, obs.object_positions)
            switch.last_step = step
            return step

    def objects_in_use(self, obs: RobotObservation) -> tuple[str, ...]:
        """The object whose pose the next schedule step steers by: r_B of Eq. 2 from the switch
        until the schedule hands back (BARE or HANDOFF, Sec. IV-B); none before an instruction
        with a schedule, and none after the handoff, when the bare policy drives."""
        with self._lock:
            switch = self._switch
            if switch is None or switch.schedule is None:
                return ()
            if switch.last_step is not None and switch.last_step.phase in (Phase.BARE, Phase.HANDOFF):
                return ()
            return (task_reference(switch.task, self.gripper(obs)),)

    def in_entry_basin(self, obs: RobotObservation) -> tuple[bool, tuple[str, ...]]:
        """ξ^B(s) ∈ S_B(g) for the current task, and the failing components (for the status)."""
        task = self.task
        if task is None or task.name not in self.reentry:
            return False, ()
        p, R = self.kinematics.fk(obs.joint_positions)
        xi = object_centric_state(task, p, R, self.gripper(obs), obs.object_positions)
        check = self.reentry[task.name].basin.contains(xi)
        return check.inside, check.failing

    # ------------------------------------------------------------------ inference step

    def plan(self, obs: RobotObservation, seed: int | None = None) -> Plan:
        """Decode one chunk for ``obs`` under the current instruction and schedule decision.

        seed: re-seed torch's RNG for this decode (the decoding noise, see the module docstring);
        None draws from the global RNG as it stands (the evaluation harness seeds it per trial)."""
        if seed is None:
            return self._plan(obs)
        import torch

        device = getattr(self.policy, "device", None)
        devices = [device] if getattr(device, "type", None) == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(int(seed))
            return self._plan(obs)

    def _plan(self, obs: RobotObservation) -> Plan:
        switch = self._switch
        if switch is None:
            raise PlanError("no instruction yet: nothing to decode")
        step = switch.last_step
        inputs = policy_inputs(obs, self.config.cameras)
        t0 = time.perf_counter()
        mode, write_norm, gains, fallback, chunk = "bare", 0.0, {}, None, None
        if step is not None and step.write_active and self.write_engine is not None:
            gains = dict(step.gains)
            p, R = self.kinematics.fk(obs.joint_positions)
            target = step.position_target if step.position_target is not None else p
            d = channel_directions(target, step.orientation_target, p, R)
            directions = {"position": d.u_p, "approach": d.u_perp, "roll": d.u_roll}
            try:
                result = self.write_engine.step(inputs, switch.text, directions, gains)
                chunk = result.chunk
                mode, write_norm = "causeway", float(result.delta.norm())
            except (FloatingPointError, ValueError, RuntimeError) as exc:
                fallback = f"write failed, bare chunk used: {exc}"
                gains = {}
        if chunk is None:
            import torch

            with torch.no_grad():
                try:
                    chunk = self.policy.decode(inputs, switch.text)
                except FloatingPointError as exc:
                    raise PlanError(str(exc)) from exc
        array = np.asarray(chunk.detach().float().cpu().numpy(), dtype=float)
        if array.ndim == 3:
            array = array[0]
        if array.ndim != 2 or array.shape[1] != 7 or not np.all(np.isfinite(array)):
            raise PlanError(f"policy chunk has shape {array.shape} or non-finite values")
        return Plan(
            chunk=array,
            obs_stamp=obs.stamp,
            mode=mode,
            schedule=step,
            write_norm=write_norm,
            gains=gains,
            latency_s=time.perf_counter() - t0,
            instruction=switch.text,
            fallback=fallback,
        )

    # ------------------------------------------------------------------ one action → joints

    def joint_target(self, joint_positions, action) -> tuple[np.ndarray, float, bool]:
        """IK target for one action from the measured joints: (q (6,), closure command, converged).

        p⁺ = p + a[:3], R⁺ = Exp(a[3:6]) R (world frame, DESIGN.md §6); the closure command a[6]
        is clipped to [0, 1] and remembered for the gripper state (``holding`` needs it).
        """
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (7,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 7 finite values, got {action!r}")
        result = self.kinematics.apply_ee_delta(joint_positions, a[:3], a[3:6])
        closure = float(np.clip(a[6], 0.0, 1.0))
        self._gripper_command = closure
        return np.asarray(result.q, dtype=float), closure, bool(result.converged)

    def phase(self) -> Phase | None:
        s = self._switch
        if s is None or s.last_step is None:
            return None
        return s.last_step.phase
