"""xArm 6 kinematics on the project's URDF (Pinocchio): FK, Jacobian and IK of the TCP frame.

DESIGN.md §5: "FK (pinocchio on the URDF) -> xi^B ... -> chunk of EE deltas -> IK (pinocchio)".
The same class serves the core controller (real robot and sim) and the sim's scripted expert.

Frames and units: world = ``link_base``; the end effector is the URDF frame ``tcp`` (fixed,
0.172 m along the flange z of ``link6``; its +z is the approach axis z_w = R_EE @ [0,0,1]).
Positions in m, angles in rad. The gripper joints do not move ``tcp``; the model is reduced to
``joint1``..``joint6`` (gripper joints locked at 0).

The 7-D policy action (conventions): p+ = p + dp, R+ = Exp(dr) R (rotation applied on the left,
world frame). :meth:`XArm6Kinematics.apply_ee_delta` turns such a delta into joint targets.

``pinocchio`` is imported lazily inside this module only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from causeway_core.geometry import so3_exp, so3_log

ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
TCP_FRAME = "tcp"


def default_urdf_path() -> Path:
    from causeway_core.paths import hardware_config_dir

    return hardware_config_dir() / "urdf" / "xarm6_with_gripper.urdf"


@dataclass(frozen=True)
class IKConfig:
    """Damped least squares IK (Levenberg-Marquardt style) parameters."""

    max_iters: int = 60
    damping: float = 1e-3          # lambda^2 added to J J^T
    pos_tol: float = 1e-4          # m
    rot_tol: float = 1e-3          # rad
    max_step: float = 0.2          # rad, per-iteration joint step cap
    rot_weight: float = 0.3        # m/rad: weighs orientation error against position error


@dataclass(frozen=True)
class IKResult:
    q: np.ndarray
    converged: bool
    pos_error: float   # m
    rot_error: float   # rad
    iterations: int


class XArm6Kinematics:
    """Pinocchio model of the xArm 6 arm (joint1..joint6) with the ``tcp`` frame."""

    def __init__(self, urdf_path: str | Path | None = None) -> None:
        import pinocchio as pin

        self._pin = pin
        path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
        if not path.is_file():
            raise FileNotFoundError(f"URDF not found: {path}")
        full = pin.buildModelFromUrdf(str(path))
        lock = [full.getJointId(n) for n in full.names[1:] if n not in ARM_JOINTS]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full))
        names = tuple(self.model.names[1:])
        if names != ARM_JOINTS:
            raise ValueError(f"URDF arm joints are {names}, expected {ARM_JOINTS}")
        if not self.model.existFrame(TCP_FRAME):
            raise ValueError(f"URDF has no frame {TCP_FRAME!r}")
        self.tcp_id = self.model.getFrameId(TCP_FRAME)
        self.data = self.model.createData()
        self.lower = np.array(self.model.lowerPositionLimit)
        self.upper = np.array(self.model.upperPositionLimit)
        self.velocity_limit = np.array(self.model.velocityLimit)

    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (6,):
            raise ValueError(f"expected 6 arm joint positions (joint1..joint6), got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"non-finite joint positions {q}")
        return q

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """TCP pose in link_base: (p (3,) m, R (3,3))."""
        pin = self._pin
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.tcp_id]
        return np.array(M.translation), np.array(M.rotation)

    def frame_pose(self, q, frame: str) -> tuple[np.ndarray, np.ndarray]:
        pin = self._pin
        q = self._check_q(q)
        if not self.model.existFrame(frame):
            raise ValueError(f"no frame {frame!r} in the reduced model")
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.model.getFrameId(frame)]
        return np.array(M.translation), np.array(M.rotation)

    def jacobian(self, q) -> np.ndarray:
        """(6,6) TCP Jacobian in the world-aligned frame: rows [v (m/s); omega (rad/s)]."""
        pin = self._pin
        q = self._check_q(q)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tcp_id, pin.LOCAL_WORLD_ALIGNED)
        return np.array(J)

    def ik(self, p_target, R_target, q_init, config: IKConfig = IKConfig()) -> IKResult:
        """Pose IK from ``q_init``: minimise [p* - p; w (log(R* R^T))] with DLS, within joint limits."""
        p_target = np.asarray(p_target, dtype=float).reshape(3)
        R_target = np.asarray(R_target, dtype=float).reshape(3, 3)
        q = np.clip(self._check_q(q_init).copy(), self.lower, self.upper)
        W = np.diag([1, 1, 1, config.rot_weight, config.rot_weight, config.rot_weight])
        e_p = e_r = np.inf
        for it in range(config.max_iters + 1):
            p, R = self.fk(q)
            e_p_vec = p_target - p
            e_r_vec = so3_log(R_target @ R.T)  # world-frame rotation error (Eq. 12 convention)
            e_p, e_r = float(np.linalg.norm(e_p_vec)), float(np.linalg.norm(e_r_vec))
            if e_p < config.pos_tol and e_r < config.rot_tol:
                return IKResult(q, True, e_p, e_r, it)
            if it == config.max_iters:
                break
            J = W @ self.jacobian(q)
            e = W @ np.concatenate([e_p_vec, e_r_vec])
            dq = J.T @ np.linalg.solve(J @ J.T + config.damping * np.eye(6), e)
            step = np.max(np.abs(dq))
            if step > config.max_step:
                dq *= config.max_step / step
            q = np.clip(q + dq, self.lower, self.upper)
        return IKResult(q, False, e_p, e_r, config.max_iters)

    def apply_ee_delta(self, q, dp, dr, config: IKConfig = IKConfig()) -> IKResult:
        """Joint targets for the action's EE increment: p+ = p + dp, R+ = Exp(dr) R (world frame)."""
        dp = np.asarray(dp, dtype=float).reshape(3)
        dr = np.asarray(dr, dtype=float).reshape(3)
        p, R = self.fk(q)
        return self.ik(p + dp, so3_exp(dr) @ R, q, config)
