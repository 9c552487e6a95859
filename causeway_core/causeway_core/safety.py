"""The safety envelope: the last gate before any command reaches the arm (DESIGN.md §5).

Every joint-space command — decoded by the policy, with or without the write, or from any other
source — passes :meth:`SafetyEnvelope.check` (or :meth:`SafetyEnvelope.check_target`, which also
refuses a target whose IK did not converge) against the robot's *measured* state. A command is
accepted (possibly slowed, below) or rejected with a cause; a rejected command is replaced by a
hold of the measured position. Two things are changed rather than rejected, both without changing
where the arm goes:

* joint targets inside the margin band of a limit are clamped to the band (the arm stops at the
  margin instead of stopping dead a hair before it);
* a command faster than ``max_joint_velocity_rad_s``, or one whose velocity changes faster than
  ``max_joint_acceleration_rad_s2`` from the previous command's, is **rate-limited**: its step is
  scaled along its own direction (every joint by the same factor s ∈ (0, 1], the largest that meets
  both limits) and counted (``RejectionLog.rate_limited``). Rejecting it instead would deadlock: the
  hold stops the arm, the next command asks the same speed again from rest, and the arm never
  moves (the acceleration bound caps a step from rest at a·dt², the velocity bound at v·dt).
  A step beyond ``max_joint_step_rad`` (0.15 rad: 1.5× the velocity-limited step at 10 Hz) is
  still rejected — too large to slow down silently (a glitch, an IK branch flip); note that the
  write's roll channel does ask joint 6 for 0.15–0.16 rad steps at times (held, counted).

The acceleration limit compares the command's joint velocity ((q_command − q_measured) / dt) with
the previous accepted command's, or with a velocity the caller passes; after a rejection or
:meth:`SafetyEnvelope.reset_motion` (a hold: the arm stops) the previous velocity is zero. A command
that cannot meet it with any s (the previous velocity is above a·dt: stopping from it in one step
would exceed the limit) is rejected (``joint_acceleration``).

Causes (stable strings, counted on /causeway/status): ``non_finite``, ``joint_limit``,
``joint_step``, ``joint_acceleration``, ``workspace``, ``tcp_step``, ``stale_joint_states``,
``stale_images``, ``missing_objects``, ``stale_objects`` (the pose the write steers by was measured
too long ago), ``stopped``, ``bad_chunk``, ``ik_failed``,
``unknown_instruction`` (an instruction naming no task, where the node holds on it),
``driver_fault`` (the arm's driver reports a latched fault on /diagnostics), ``competing_publisher``
(a second publisher of /joint_states, or another publisher of the commands the node sends).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CAUSES = (
    "non_finite",
    "joint_limit",
    "joint_step",
    "joint_acceleration",
    "workspace",
    "tcp_step",
    "stale_joint_states",
    "stale_images",
    "missing_objects",
    "stale_objects",
    "stopped",
    "bad_chunk",
    "ik_failed",
    "unknown_instruction",
    "driver_fault",
    "competing_publisher",
)


@dataclass(frozen=True)
class WorkspaceBox:
    """Axis-aligned TCP box in ``link_base`` (m)."""

    x: tuple[float, float]
    y: tuple[float, float]
    z: tuple[float, float]

    def contains(self, p: np.ndarray) -> bool:
        return all(lo <= float(v) <= hi for v, (lo, hi) in zip(p, (self.x, self.y, self.z)))


@dataclass(frozen=True)
class SafetyConfig:
    """Limits of the envelope (hardware_config/config/safety.yaml)."""

    workspace: WorkspaceBox
    joint_limit_margin_rad: float = 0.02
    max_joint_velocity_rad_s: float = 1.0
    max_joint_acceleration_rad_s2: float = 10.0
    max_joint_jerk_rad_s3: float = 100.0  # the driver's limit (ruckig); commands are not checked for jerk
    max_joint_step_rad: float = 0.15
    max_tcp_step_m: float = 0.04
    stale_joint_states_s: float = 0.25
    stale_images_s: float = 0.5
    stale_objects_s: float = 2.0

    def __post_init__(self) -> None:
        for name in (
            "joint_limit_margin_rad", "max_joint_velocity_rad_s", "max_joint_acceleration_rad_s2",
            "max_joint_jerk_rad_s3", "max_joint_step_rad",
            "max_tcp_step_m", "stale_joint_states_s", "stale_images_s", "stale_objects_s",
        ):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
                raise ValueError(f"safety.{name} must be a finite number >= 0, got {v!r}")
        for axis in ("x", "y", "z"):
            lo, hi = getattr(self.workspace, axis)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"safety.workspace.{axis} must be [low, high] with low < high")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "safety.yaml") -> "SafetyConfig":
        if not isinstance(data, Mapping):
            raise ValueError(f"{where}: expected a mapping")
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{where}: unknown keys {unknown}")
        if "workspace" not in data:
            raise ValueError(f"{where}: missing key 'workspace'")
        ws = data["workspace"]
        if not isinstance(ws, Mapping) or set(ws) != {"x", "y", "z"}:
            raise ValueError(f"{where}: workspace needs exactly x, y, z ranges")
        try:
            box = WorkspaceBox(**{k: (float(v[0]), float(v[1])) for k, v in ws.items()})
        except (TypeError, ValueError, IndexError) as exc:
            raise ValueError(f"{where}: workspace ranges must be [low, high] numbers") from exc
        rest = {k: v for k, v in data.items() if k != "workspace"}
        return cls(workspace=box, **rest)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "SafetyConfig":
        from causeway_core.paths import config_file

        path = Path(path) if path is not None else config_file("safety.yaml")
        return cls.from_mapping(yaml.safe_load(path.read_text()), where=str(path))


@dataclass(frozen=True)
class Verdict:
    """Outcome of one check: ``command`` is what may be sent (the hold when rejected); ``scale`` is
    the factor the step was rate-limited by (1.0: sent as asked)."""

    accepted: bool
    command: np.ndarray  # (6,) joint targets, rad
    cause: str | None = None
    detail: str = ""
    scale: float = 1.0


@dataclass
class RejectionLog:
    """Counts rejections per cause, and rate-limited commands; ``report`` is called once per cause
    (first occurrence)."""

    report: Callable[[str, str], None] | None = None
    counts: Counter = field(default_factory=Counter)
    rate_limited: int = 0

    def record(self, cause: str, detail: str) -> None:
        if cause not in CAUSES:
            raise ValueError(f"unknown rejection cause {cause!r}")
        first = self.counts[cause] == 0
        self.counts[cause] += 1
        if first and self.report is not None:
            self.report(cause, detail)

    def as_lists(self) -> tuple[list[str], list[int]]:
        causes = [c for c in CAUSES if self.counts[c]]
        return causes, [int(self.counts[c]) for c in causes]


def rate_limit_scale(step: np.ndarray, v_previous: np.ndarray, dt: float, v_max: float, a_max: float) -> float | None:
    """The largest s in [0, 1] with |s·step/dt| <= v_max and |s·step/dt − v_previous| <= a_max·dt on
    every joint (rad, rad/s, s), or None when no s meets the acceleration bound (|v_previous| > a_max·dt
    on a joint the step cannot bring back)."""
    v_cmd = step / dt
    hi = 1.0
    peak = float(np.abs(v_cmd).max())
    if peak > v_max:
        hi = v_max / peak
    lo = 0.0
    dv = a_max * dt + 1e-12
    for c, p in zip(v_cmd, v_previous):  # s·c within [p − dv, p + dv]
        if abs(c) < 1e-15:
            if abs(p) > dv:
                return None
            continue
        a, b = (p - dv) / c, (p + dv) / c
        lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
    return hi if hi >= lo else None


class SafetyEnvelope:
    """Joint limits, joint step, velocity and acceleration limits, TCP workspace box and TCP step
    (DESIGN.md §5).

    ``fk`` maps 6 joint positions to the TCP pose (p, R) — the same Pinocchio model the controller
    uses (``XArm6Kinematics.fk``). ``lower``/``upper`` are the URDF joint limits (rad).
    """

    def __init__(self, config: SafetyConfig, lower, upper, fk, log: RejectionLog | None = None):
        self.config = config
        self.lower = np.asarray(lower, dtype=float) + config.joint_limit_margin_rad
        self.upper = np.asarray(upper, dtype=float) - config.joint_limit_margin_rad
        if self.lower.shape != (6,) or np.any(self.lower >= self.upper):
            raise ValueError("joint limits must be 6 pairs with lower < upper (after the margin)")
        self.fk = fk
        self.log = log or RejectionLog()
        self._v_last = np.zeros(6)  # joint velocity of the last accepted command (0 after a hold)

    def reset_motion(self) -> None:
        """The arm was stopped (a hold): the next command accelerates from rest."""
        self._v_last = np.zeros(6)

    def reject(self, cause: str, hold: np.ndarray, detail: str) -> Verdict:
        self.log.record(cause, detail)
        self._v_last = np.zeros(6)  # a rejected command is replaced by a hold
        return Verdict(False, np.array(hold, dtype=float), cause, detail)

    def check_target(self, q_measured, q_target, dt: float, converged: bool, v_previous=None) -> Verdict:
        """:meth:`check` for an IK solution: a target whose IK did not converge is never sent
        (cause ``ik_failed``, hold at the measured joints), whatever it is."""
        if not converged:
            q_now = np.asarray(q_measured, dtype=float).reshape(-1)
            return self.reject("ik_failed", q_now, "IK did not converge: holding instead of sending its best guess")
        return self.check(q_measured, q_target, dt, v_previous)

    def check(self, q_measured, q_command, dt: float, v_previous=None) -> Verdict:
        """Accept ``q_command`` (rad) to be reached ``dt`` s from now — rate-limited along its
        direction if it is too fast (module docstring) — or reject it (hold).
        ``v_previous`` (rad/s): the joint velocity to accelerate from (default: the last accepted
        command's)."""
        cfg = self.config
        q_now = np.asarray(q_measured, dtype=float).reshape(-1)
        q_cmd = np.asarray(q_command, dtype=float).reshape(-1)
        if q_now.shape != (6,) or not np.all(np.isfinite(q_now)):
            raise ValueError(f"measured joint positions must be 6 finite values, got {q_now}")
        if q_cmd.shape != (6,) or not np.all(np.isfinite(q_cmd)):
            return self.reject("non_finite", q_now, f"command {q_cmd} is not 6 finite values")
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be > 0, got {dt}")
        band = cfg.joint_limit_margin_rad + 1e-9
        if np.any(q_cmd < self.lower - band) or np.any(q_cmd > self.upper + band):
            bad = np.flatnonzero((q_cmd < self.lower - band) | (q_cmd > self.upper + band))
            return self.reject("joint_limit", q_now, f"joints {[int(i) + 1 for i in bad]} outside limits")
        q_cmd = np.clip(q_cmd, self.lower, self.upper)
        step = q_cmd - q_now
        if float(np.abs(step).max()) > cfg.max_joint_step_rad:
            j = int(np.abs(step).argmax())
            return self.reject("joint_step", q_now, f"joint{j + 1} step {abs(step[j]):.3f} rad > {cfg.max_joint_step_rad}")
        v_prev = self._v_last if v_previous is None else np.asarray(v_previous, dtype=float).reshape(-1)
        if v_prev.shape != (6,) or not np.all(np.isfinite(v_prev)):
            raise ValueError(f"previous joint velocity must be 6 finite values, got {v_prev}")
        scale = rate_limit_scale(step, v_prev, dt, cfg.max_joint_velocity_rad_s, cfg.max_joint_acceleration_rad_s2)
        if scale is None:
            j = int(np.abs(v_prev).argmax())
            return self.reject("joint_acceleration", q_now, f"joint{j + 1} cannot change from {v_prev[j]:.2f} rad/s "
                               f"within {cfg.max_joint_acceleration_rad_s2} rad/s^2")
        if scale < 1.0:
            q_cmd = q_now + scale * step
        v_cmd = (q_cmd - q_now) / dt
        p_cmd, _ = self.fk(q_cmd)
        if not cfg.workspace.contains(p_cmd):
            return self.reject("workspace", q_now, f"TCP {np.round(p_cmd, 3).tolist()} outside the workspace box")
        p_now, _ = self.fk(q_now)
        tcp_step = float(np.linalg.norm(p_cmd - p_now))
        if tcp_step > cfg.max_tcp_step_m:
            return self.reject("tcp_step", q_now, f"TCP step {tcp_step * 1000:.0f} mm > {cfg.max_tcp_step_m * 1000:.0f} mm")
        self._v_last = v_cmd
        if scale < 1.0:
            self.log.rate_limited += 1
        return Verdict(True, q_cmd, scale=float(scale))
