"""The evaluated methods as strategies plugged into the ONE controller (paper Sec. V-A).

Every method runs :class:`causeway_core.controller.CausewayController` — the class the ROS policy
node runs (DESIGN.md §2) — and differs only in what is plugged into it:

* ``bare``      ControllerConfig(method="bare"): the policy under ℓ_B, nothing else.
* ``causeway``  ControllerConfig(method="causeway"): schedule (Sec. IV-B) + representation write
                (Sec. IV-A) through the controller's own WriteEngine.
* ``cpg``       method "bare" with the policy wrapped in :class:`ContrastivePolicy` (mode "cpg"):
                every decode after the switch is v_A + w (v_B − v_A) (baselines.cpg_decode).
* ``caa``       the same wrapper in mode "caa": δ = α·unit(h̄_L(x, ℓ_B) − h̄_L(x, ℓ_A)) written at
                the Causeway site through the same DeltaInjection (baselines.caa_decode).
* ``action``    method "causeway" (same schedule, same gains on/off), with the controller's
                ``write_engine`` replaced by :class:`ActionResidualEngine`: the state-directed
                signal is added to the decoded actions instead of the representation
                (baselines.action_residual).
* ``placement``, ``servo_single``, ``servo_wrist_first``: privileged references (sim only,
                external state manipulation): at the switch the arm is teleported to / servoed
                to B's open-phase T* (closed-phase T* if it holds o_B), then the bare policy runs.
                See :class:`ServoReference`.

No controller change is needed: ``CausewayController`` already accepts ``policy`` and
``write_engine`` objects; the strategies implement the parts of those interfaces it calls.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import torch

from causeway_core.eval.config import REFERENCE_METHODS, EvalConfig


class ContrastivePolicy:
    """FrozenPolicy proxy whose ``decode`` contrasts ℓ_B with the source instruction ℓ_A.

    Before :meth:`set_source` (or when decoding ℓ_A itself) it is the plain policy. All other
    attributes (write_site, root, prepare, ...) are the wrapped policy's.
    """

    def __init__(self, policy, mode: str, strength: float):
        if mode not in ("cpg", "caa"):
            raise ValueError(f"contrastive mode must be 'cpg' or 'caa', got {mode!r}")
        self._policy = policy
        self.mode = mode
        self.strength = float(strength)
        self.source_instruction: str | None = None

    def set_source(self, instruction: str | None) -> None:
        self.source_instruction = instruction

    def __getattr__(self, name: str):
        return getattr(self._policy, name)

    def decode(self, obs: Mapping[str, Any], instruction: str | None, delta: torch.Tensor | None = None):
        from causeway_core.baselines import CAAConfig, CPGConfig, caa_decode, cpg_decode

        src = self.source_instruction
        if delta is not None or src is None or instruction == src:
            return self._policy.decode(obs, instruction, delta)
        if self.mode == "cpg":
            return cpg_decode(self._policy, obs, src, instruction, CPGConfig(weight=self.strength))
        return caa_decode(self._policy, obs, src, instruction, CAAConfig(gain=self.strength))


@dataclass
class ResidualResult:
    """What the controller reads from a write step: the chunk and δ (none: zero vector)."""

    chunk: torch.Tensor
    delta: torch.Tensor


class ActionResidualEngine:
    """Stands in for the controller's WriteEngine: bare decode + Cartesian residual (baseline 4)."""

    def __init__(self, policy, residual):
        self.policy = policy
        self.residual = residual

    def step(self, obs, instruction, directions, gains) -> ResidualResult:
        from causeway_core.baselines import action_residual

        with torch.no_grad():
            chunk = self.policy.decode(obs, instruction)
        out = action_residual(chunk, directions, gains, self.residual)
        return ResidualResult(chunk=out, delta=torch.zeros(1))


def build_controller(ctx, method: str):
    """A fresh CausewayController for one trial of ``method`` (returns (controller, contrastive))."""
    from causeway_core.baselines import ActionResidualGains
    from causeway_core.controller import CausewayController, ControllerConfig

    cfg: EvalConfig = ctx.config
    n = ctx.n_action_steps
    policy, engine, contrastive = ctx.policy, None, None
    if method == "causeway":
        cc = ControllerConfig(method="causeway", n_action_steps=n)
    elif method == "action":
        r = cfg.baselines.action_residual
        engine = ActionResidualEngine(ctx.policy, ActionResidualGains(r.position, r.approach, r.roll, r.gripper))
        cc = ControllerConfig(method="causeway", n_action_steps=n)
    elif method in ("cpg", "caa"):
        strength = cfg.baselines.cpg_weight if method == "cpg" else cfg.baselines.caa_gain
        contrastive = policy = ContrastivePolicy(ctx.policy, method, strength)
        cc = ControllerConfig(method="bare", n_action_steps=n)
    elif method == "bare" or method in REFERENCE_METHODS:
        cc = ControllerConfig(method="bare", n_action_steps=n)
    else:
        raise ValueError(f"unknown method {method!r}")
    controller = CausewayController(policy, ctx.kinematics, ctx.library, ctx.reentry, ctx.gains,
                                    ctx.schedule_config, ctx.basin_config, cc, write_engine=engine)
    return controller, contrastive


# ----------------------------------------------------------------------------- references


def object_positions(world) -> dict[str, np.ndarray]:
    return {n: p for n, (p, _q) in world.object_poses().items()}


def reference_target(ctx, world, task: str) -> tuple[str, np.ndarray, np.ndarray, float]:
    """(phase, p*, R*, closure) of ``task`` for the privileged references: the closed-phase T*
    when the hand (privileged sim contact) holds o_B of a pick-and-place task, else the open-phase
    T*; closure is T*'s demonstrated gripper state (1 while holding o_B)."""
    from causeway_core.state import CLOSED_PHASE, OPEN_PHASE

    spec = ctx.library[task]
    targets = ctx.reentry[task].targets
    holding = world.held_object() == spec.manipulated_object
    phase = CLOSED_PHASE if (spec.has_grasp and holding and CLOSED_PHASE in targets.targets) else OPEN_PHASE
    p, R = targets[phase].world_pose(object_positions(world))
    return phase, p, R, targets[phase].gripper_closure


def place_at_target(ctx, world, task: str) -> dict[str, Any]:
    """State placement (reference): teleport the arm to B's open-phase T* by IK, the gripper in
    T*'s demonstrated state (open, or closed empty for a press task whose demonstrations travel
    closed); the scene is kept (a held object drops)."""
    from causeway_core.state import OPEN_PHASE

    target = ctx.reentry[task].targets[OPEN_PHASE]
    p, R = target.world_pose(object_positions(world))
    res = ctx.kinematics.ik(p, R, world.arm_q())
    world.set_joint_state(res.q, target.gripper_closure)
    return {"ik_converged": bool(res.converged), "ik_position_error_m": float(res.pos_error),
            "ik_rotation_error_rad": float(res.rot_error), "gripper_closure": target.gripper_closure}


def _log(R: np.ndarray) -> np.ndarray:
    from causeway_core.geometry import so3_log

    return np.asarray(so3_log(R), dtype=float)


@dataclass
class ServoReference:
    """External Cartesian servo to B's T* (reference; uses privileged object poses).

    single-point: straight to (p*, R*), translation and rotation together. wrist-first: lift by
    ``wrist_first_lift_m``, rotate the wrist to R* in place, go to the pre-point p0 = p* − d0 ẑ*
    (Eq. 17), then to p*. A closed gripper not holding o_B is opened first; on the way the
    gripper is commanded to T*'s demonstrated state. Each call of :meth:`act` returns one 7-D
    action (DESIGN.md §6) or None when the servo is done.
    """

    ctx: Any
    task: str
    wrist_first: bool
    waypoints: list = field(default_factory=list)
    steps: int = 0
    releasing: bool = False
    gripper_cmd: float = 0.0
    done_reason: str | None = None

    def start(self, world) -> None:
        cfg = self.ctx.config.references
        phase, p_star, R_star, self.gripper_cmd = reference_target(self.ctx, world, self.task)
        self.releasing = phase != "closed" and world.gripper_closure() > 0.1
        p, R = world.ee_pose()
        if self.wrist_first:
            lift = p + np.array([0.0, 0.0, cfg.wrist_first_lift_m])
            d0 = self.ctx.schedule_config.prepoint_distance_m
            p0 = p_star - d0 * (R_star @ np.array([0.0, 0.0, 1.0]))
            self.waypoints = [(lift, R), (lift, R_star), (p0, R_star), (p_star, R_star)]
        else:
            self.waypoints = [(p_star, R_star)]
        self.target_phase = phase

    def act(self, world) -> np.ndarray | None:
        cfg = self.ctx.config.references
        if self.steps >= cfg.servo_max_steps:
            self.done_reason = "step budget"
            return None
        self.steps += 1
        if self.releasing:
            if world.gripper_closure() < 0.1:
                self.releasing = False
            else:
                return np.array([0, 0, 0, 0, 0, 0, 0.0])
        while self.waypoints:
            p_goal, R_goal = self.waypoints[0]
            p, R = world.ee_pose()
            dp = p_goal - p
            dr = _log(R_goal @ R.T)
            if np.linalg.norm(dp) < cfg.servo_reached_m and np.linalg.norm(dr) < cfg.servo_reached_rad:
                self.waypoints.pop(0)
                continue
            d = float(np.linalg.norm(dp))
            if d > cfg.servo_speed_m:
                dp = dp * cfg.servo_speed_m / d
            a = float(np.linalg.norm(dr))
            if a > cfg.servo_rate_rad:
                dr = dr * cfg.servo_rate_rad / a
            return np.concatenate([dp, dr, [self.gripper_cmd]])
        self.done_reason = "reached T*"
        return None

