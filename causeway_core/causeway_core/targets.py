"""The re-entry target T*, the pre-point T0 and the handoff neighbourhood (paper Sec. IV-A
"Target", Sec. IV-B, Eq. 17).

The T* rule — one fixed rule for every task and model, never tuned per task
(:class:`~causeway_core.config.TargetRuleConfig` holds its two distances):

* **Open phase** (approach, gripper open). In every demonstration of B take the contact pose
  (:func:`causeway_core.state.contact_step`: first closing command, or closest approach for
  tasks without a grasp) and walk back along the demonstration to the first point — going
  backwards — whose straight-line distance from the contact position reaches
  ``approach_offset_m`` (0.12 m, the "pose on the demonstrated approach 120 mm before contact"
  of Sec. III-B). Between the two bracketing steps the point is interpolated linearly in that
  distance (position, and the o_B position) and geodesically in rotation. If the whole
  pre-contact path is closer than that, step 0 is used.
* **Closed phase** (holding o_B; pick-and-place only). From grasp completion
  (:func:`causeway_core.state.grasp_completion_step`) walk forward through the start of the
  placement segment (the closed-phase demonstrated set) to the first point whose distance from
  the grasp position reaches ``placement_offset_m`` (0.05 m: lifted clear), interpolated the
  same way; the segment's last step if it never does.
* Each sample is expressed relative to the phase's task reference (o_B for open, d_B for closed),
  so T* follows the object: ``p* = p_ref + offset``. The offsets are averaged arithmetically over
  demonstrations; the orientations by their Karcher (geodesic L2) mean on SO(3), started from the
  chordal mean ``project_to_so3(Σ R_i)``. World-frame orientation is kept as is: object
  orientations are fixed in the evaluation settings (Sec. III-B).

The pre-point is ``T0 = (p* − d0 ẑ*_w, R*)`` with ``ẑ*_w = R* ẑ`` (Eq. 17). The handoff
neighbourhood is ``|p − p*| ≤ position_m`` and ``angle(ẑ_w, ẑ*_w) ≤ approach_axis`` (roll not
included; the roll channel is off during the dwell).

Targets serialise to plain dicts (YAML/JSON) so precomputed targets ship with a policy.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from causeway_core.config import BasinConfig, Neighbourhood, TargetRuleConfig
from causeway_core.geometry import (
    Z_AXIS,
    _rot,
    _vec3,
    angle_between,
    matrix_from_quat_xyzw,
    project_to_so3,
    quat_xyzw_from_matrix,
    so3_exp,
    so3_log,
)
from causeway_core.state import (
    CLOSED_PHASE,
    OPEN_PHASE,
    Demonstration,
    contact_step,
    placement_segment,
)
from causeway_core.tasks import TaskSpec

__all__ = [
    "RULE_NAME",
    "ReentryTarget",
    "TaskTargets",
    "extract_target",
    "extract_task_targets",
    "in_neighbourhood",
    "mean_rotation",
    "prepoint",
]

#: Identifier of the rule implemented here, stored with every serialised target.
RULE_NAME = "contact-distance-karcher-v1"


def mean_rotation(rotations: Sequence[np.ndarray], iterations: int = 20, tol: float = 1e-12) -> np.ndarray:
    """Karcher mean of rotations: argmin_R Σ |log(R_i Rᵀ)|², by fixed-point iteration
    ``R ← Exp(mean_i log(R_i Rᵀ)) R`` from the chordal mean ``project_to_so3(Σ R_i)``."""
    Rs = [_rot(R, f"rotations[{i}]") for i, R in enumerate(rotations)]
    if not Rs:
        raise ValueError("mean_rotation needs at least one rotation")
    mean = project_to_so3(np.sum(Rs, axis=0))
    for _ in range(iterations):
        step = np.mean([so3_log(R @ mean.T) for R in Rs], axis=0)
        mean = so3_exp(step) @ mean
        if float(step @ step) < tol:
            break
    return project_to_so3(mean)


def prepoint(p_star, R_star, d0: float) -> np.ndarray:
    """Eq. 17: ``p0 = p* − d0 ẑ*_w`` with ``ẑ*_w = R* ẑ`` (m). T0 = (p0, R*)."""
    if not math.isfinite(d0) or d0 < 0:
        raise ValueError(f"d0 must be finite and >= 0, got {d0}")
    return _vec3(p_star, "p_star") - float(d0) * (_rot(R_star, "R_star") @ Z_AXIS)


def in_neighbourhood(p, R, p_star, R_star, neighbourhood: Neighbourhood) -> bool:
    """Handoff neighbourhood of T* (Sec. IV-B): position within ``position_m`` and approach axis
    within ``approach_axis_deg`` of ẑ*_w."""
    dist = float(np.linalg.norm(_vec3(p, "p") - _vec3(p_star, "p_star")))
    axis = angle_between(_rot(R, "R") @ Z_AXIS, _rot(R_star, "R_star") @ Z_AXIS)
    return dist <= neighbourhood.position_m and axis <= neighbourhood.approach_axis_rad


@dataclass(frozen=True)
class ReentryTarget:
    """T* of one task and gripper phase, relative to the phase's task reference.

    offset (m) = p* − p_ref in the world frame; rotation = R* (world); position_spread_m and
    rotation_spread_rad are the RMS deviations of the per-demonstration samples from the mean
    (how consistent the demonstrations were); n_short counts demonstrations whose path was
    shorter than the rule's distance (their end sample was used).
    """

    task: str
    phase: str
    reference: str
    offset: np.ndarray
    rotation: np.ndarray
    rule: str
    distance_m: float
    n_demonstrations: int
    n_short: int
    position_spread_m: float
    rotation_spread_rad: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", _vec3(self.offset, "offset"))
        object.__setattr__(self, "rotation", _rot(self.rotation, "rotation"))
        if self.phase not in (OPEN_PHASE, CLOSED_PHASE):
            raise ValueError(f"phase must be {OPEN_PHASE!r} or {CLOSED_PHASE!r}, got {self.phase!r}")

    def world_pose(self, object_positions: Mapping[str, Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
        """(p*, R*) in ``link_base`` given the current object positions."""
        if self.reference not in object_positions:
            raise KeyError(f"target of {self.task!r} needs the pose of {self.reference!r}")
        return _vec3(object_positions[self.reference], self.reference) + self.offset, self.rotation.copy()

    def to_dict(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "phase": self.phase,
            "reference": self.reference,
            "offset_m": [float(x) for x in self.offset],
            "rotation_xyzw": [float(x) for x in quat_xyzw_from_matrix(self.rotation)],
            "rule": self.rule,
            "distance_m": float(self.distance_m),
            "n_demonstrations": int(self.n_demonstrations),
            "n_short": int(self.n_short),
            "position_spread_m": float(self.position_spread_m),
            "rotation_spread_rad": float(self.rotation_spread_rad),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ReentryTarget":
        keys = {
            "task", "phase", "reference", "offset_m", "rotation_xyzw", "rule", "distance_m",
            "n_demonstrations", "n_short", "position_spread_m", "rotation_spread_rad",
        }
        if not isinstance(d, Mapping):
            raise ValueError("a serialised target must be a mapping")
        unknown, missing = sorted(set(d) - keys), sorted(keys - set(d))
        if unknown or missing:
            raise ValueError(f"serialised target: unknown keys {unknown}, missing keys {missing}")
        if d["rule"] != RULE_NAME:
            raise ValueError(f"serialised target was made by rule {d['rule']!r}, this code implements {RULE_NAME!r}")
        return cls(
            task=str(d["task"]),
            phase=str(d["phase"]),
            reference=str(d["reference"]),
            offset=np.asarray(d["offset_m"], dtype=float),
            rotation=matrix_from_quat_xyzw(np.asarray(d["rotation_xyzw"], dtype=float)),
            rule=str(d["rule"]),
            distance_m=float(d["distance_m"]),
            n_demonstrations=int(d["n_demonstrations"]),
            n_short=int(d["n_short"]),
            position_spread_m=float(d["position_spread_m"]),
            rotation_spread_rad=float(d["rotation_spread_rad"]),
        )


@dataclass(frozen=True)
class TaskTargets:
    """T* for each gripper phase of one task (closed phase only for pick-and-place)."""

    task: str
    targets: Mapping[str, ReentryTarget]

    def __post_init__(self) -> None:
        if OPEN_PHASE not in self.targets:
            raise ValueError(f"targets of {self.task!r} need an open-phase target")
        for phase, t in self.targets.items():
            if t.phase != phase or t.task != self.task:
                raise ValueError(f"target {phase!r} does not belong to {self.task!r}/{phase!r}")

    def __getitem__(self, phase: str) -> ReentryTarget:
        return self.targets[phase]

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "targets": {ph: t.to_dict() for ph, t in self.targets.items()}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TaskTargets":
        if not isinstance(d, Mapping) or set(d) != {"task", "targets"}:
            raise ValueError("serialised task targets must be a mapping with keys 'task', 'targets'")
        return cls(str(d["task"]), {str(ph): ReentryTarget.from_dict(t) for ph, t in d["targets"].items()})

    def save(self, path: str | Path) -> None:
        """Write as ``.json`` or ``.yaml``/``.yml`` (by suffix)."""
        path = Path(path)
        if path.suffix == ".json":
            path.write_text(json.dumps(self.to_dict(), indent=2))
        elif path.suffix in (".yaml", ".yml"):
            import yaml

            path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        else:
            raise ValueError(f"unknown target file type {path.suffix!r}; use .json or .yaml")

    @classmethod
    def load(cls, path: str | Path) -> "TaskTargets":
        path = Path(path)
        if path.suffix == ".json":
            return cls.from_dict(json.loads(path.read_text()))
        if path.suffix in (".yaml", ".yml"):
            import yaml

            return cls.from_dict(yaml.safe_load(path.read_text()))
        raise ValueError(f"unknown target file type {path.suffix!r}; use .json or .yaml")


def _sample_at_distance(
    demo: Demonstration, ref_pos: np.ndarray, steps: Sequence[int], anchor: np.ndarray, distance: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Walk ``steps`` (ordered away from the anchor); return (offset, R, short) at the first point
    whose distance from ``anchor`` reaches ``distance``, interpolated between bracketing steps."""
    prev = None
    for t in steps:
        d = float(np.linalg.norm(demo.ee_pos[t] - anchor))
        if d >= distance:
            if prev is None:
                return demo.ee_pos[t] - ref_pos[t], demo.ee_rot[t], False
            d_prev = float(np.linalg.norm(demo.ee_pos[prev] - anchor))
            s = (distance - d_prev) / (d - d_prev) if d > d_prev else 1.0
            pos = (1 - s) * demo.ee_pos[prev] + s * demo.ee_pos[t]
            ref = (1 - s) * ref_pos[prev] + s * ref_pos[t]
            R = so3_exp(s * so3_log(demo.ee_rot[t] @ demo.ee_rot[prev].T)) @ demo.ee_rot[prev]
            return pos - ref, R, False
        prev = t
    last = steps[-1]
    return demo.ee_pos[last] - ref_pos[last], demo.ee_rot[last], True


def extract_target(
    demos: Sequence[Demonstration],
    task: TaskSpec,
    phase: str,
    basin_config: BasinConfig,
    rule: TargetRuleConfig,
) -> ReentryTarget:
    """T* of ``task`` in gripper phase ``phase`` by the module's fixed rule (see module docstring)."""
    if not demos:
        raise ValueError(f"no demonstrations of task {task.name!r}")
    th = basin_config.gripper
    offsets, rotations, n_short = [], [], 0
    for i, demo in enumerate(demos):
        if demo.task != task.name:
            raise ValueError(f"demonstration {i} is of task {demo.task!r}, not {task.name!r}")
        if phase == OPEN_PHASE:
            reference = task.manipulated_object
            t_c = contact_step(demo, task, th, i)
            steps = list(range(t_c, -1, -1))
            distance = rule.approach_offset_m
        elif phase == CLOSED_PHASE:
            if not task.has_grasp:
                raise ValueError(f"task {task.name!r} has no grasp, so no closed-phase target")
            reference = task.destination
            seg = placement_segment(demo, task, th, basin_config.demonstrated_set.placement_steps, i)
            steps = list(range(seg.start, max(seg.stop, seg.start + 1)))
            distance = rule.placement_offset_m
        else:
            raise ValueError(f"phase must be {OPEN_PHASE!r} or {CLOSED_PHASE!r}, got {phase!r}")
        if reference not in demo.object_pos:
            raise KeyError(f"demonstration {i} of {task.name!r} has no pose for {reference!r}")
        anchor = demo.ee_pos[steps[0]]
        off, R, short = _sample_at_distance(demo, demo.object_pos[reference], steps, anchor, distance)
        offsets.append(off)
        rotations.append(R)
        n_short += int(short)
    offsets_arr = np.asarray(offsets)
    mean_offset = offsets_arr.mean(axis=0)
    R_star = mean_rotation(rotations)
    pos_spread = float(np.sqrt(np.mean(np.sum((offsets_arr - mean_offset) ** 2, axis=1))))
    rot_spread = float(np.sqrt(np.mean([np.sum(so3_log(R @ R_star.T) ** 2) for R in rotations])))
    return ReentryTarget(
        task=task.name,
        phase=phase,
        reference=reference,
        offset=mean_offset,
        rotation=R_star,
        rule=RULE_NAME,
        distance_m=distance,
        n_demonstrations=len(demos),
        n_short=n_short,
        position_spread_m=pos_spread,
        rotation_spread_rad=rot_spread,
    )


def extract_task_targets(
    demos: Sequence[Demonstration], task: TaskSpec, basin_config: BasinConfig, rule: TargetRuleConfig
) -> TaskTargets:
    """T* for every gripper phase the task has (open; plus closed for pick-and-place)."""
    phases = [OPEN_PHASE] + ([CLOSED_PHASE] if task.has_grasp else [])
    return TaskTargets(task.name, {ph: extract_target(demos, task, ph, basin_config, rule) for ph in phases})
