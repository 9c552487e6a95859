"""The re-entry target T*, the pre-point T0 and the handoff neighbourhood (paper Sec. IV-A
"Target", Sec. IV-B, Eq. 17).

The T* rule — one fixed rule for every task and model, never tuned per task
(:class:`~causeway_core.config.TargetRuleConfig` holds its parameters). T* is a state the
demonstrations **visit**: an element of the phase's demonstrated set M_B (Sec. III-B), never an
average of states (an average of two yaw modes is a pose no demonstration visits).

1. **One candidate per demonstration.** Walk the demonstration's states of the phase segment
   away from its anchor and take the first *visited* state whose straight-line distance from the
   anchor reaches the rule's distance:
   * open phase (approach, up to first contact): anchor = the contact state (the segment's last
     step, :func:`causeway_core.state.contact_step`), walking backwards, distance
     ``approach_offset_m`` (0.12 m: "a pose on the demonstrated approach 120 mm before contact");
   * closed phase (holding o_B; pick-and-place): anchor = grasp completion (the segment's first
     step), walking forwards, distance ``placement_offset_m`` (0.05 m: lifted clear).
   A demonstration whose segment never gets that far gives its farthest state (counted in
   ``n_short``).
2. **The medoid.** T* is the candidate with the least summed distance to the others in ξ-space,
   the components scaled by the entry-basin tolerances (position / ``position_m``, approach axis
   / ``approach_axis_deg``, roll / the roll band's half-width), with the parallel gripper's
   half-turn symmetry: a hand rolled by π about its approach axis is the same grasp, so the
   roll distance is the smaller of the two.
3. **Support.** ``support`` = the share of candidates that agree with T* on the hand's
   orientation and gripper state: approach axis within ``approach_axis_deg``, roll within the roll
   band (either half-turn), the same gripper label. Below ``min_support`` the demonstrations do not
   agree on one re-entry state (orientation modes beyond the half-turn, a gripper state that
   differs between demonstrations) and the rule refuses the task; fewer than
   ``min_demonstrations`` demonstrations too. Position is not part of the test: relative to d_B
   it legitimately varies with the scene layout (the bowl is picked where it stood), and S_B(g)
   is a union over all demonstrated states anyway; its spread is reported.

T* keeps everything of the visited state that the policy conditions on and the references need:
its offset from the phase's task reference (o_B open, d_B closed; ``p* = p_ref + offset``, so T*
follows the object), R* (world frame: object orientations are fixed in the evaluation settings,
Sec. III-B), the gripper label (the button's demonstrations travel with the fingers closed, so its
T* is a closed-empty state) and where it came from (demonstration, step).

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

from causeway_core.config import BasinConfig, BasinTolerances, Neighbourhood, TargetRuleConfig
from causeway_core.geometry import (
    Z_AXIS,
    _rot,
    _vec3,
    angle_between,
    matrix_from_quat_xyzw,
    quat_xyzw_from_matrix,
    roll_offset,
    so3_exp,
)
from causeway_core.state import (
    CLOSED_PHASE,
    OPEN_PHASE,
    DemonstratedSet,
    Demonstration,
    demonstrated_set,
)
from causeway_core.tasks import TaskSpec

__all__ = [
    "HALF_TURN",
    "RULE_NAME",
    "ReentryTarget",
    "TargetRuleError",
    "TaskTargets",
    "extract_target",
    "extract_task_targets",
    "in_neighbourhood",
    "prepoint",
    "target_from_set",
]

#: Identifier of the rule implemented here, stored with every serialised target.
RULE_NAME = "visited-medoid-v2"
#: The parallel gripper's symmetry: rolled by π about its own approach axis (R @ HALF_TURN).
HALF_TURN = so3_exp(math.pi * Z_AXIS)


class TargetRuleError(ValueError):
    """The demonstrations of a task do not support a T* (too few, bimodal, too spread)."""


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

    offset (m) = p* − p_ref in the world frame; rotation = R* (world); gripper_label = the
    visited state's discrete gripper state (:func:`causeway_core.state.gripper_label`);
    position_spread_m and rotation_spread_rad are the RMS deviations of the per-demonstration
    candidates from T* (rotation modulo the half-turn); support = the share of candidates inside
    T*'s tolerance box; n_short counts demonstrations whose segment was shorter than the rule's
    distance (their farthest state was the candidate); source = (demonstration, step) of T*.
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
    gripper_label: str = "open"
    support: float = 1.0
    source: tuple[int, int] = (-1, -1)

    @property
    def gripper_closure(self) -> float:
        """Closure (0 open, 1 closed) of the visited state: what a placement at T* sets."""
        return 0.0 if self.gripper_label == "open" else 1.0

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
            "gripper_label": self.gripper_label,
            "support": float(self.support),
            "source": [int(x) for x in self.source],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ReentryTarget":
        keys = {
            "task", "phase", "reference", "offset_m", "rotation_xyzw", "rule", "distance_m",
            "n_demonstrations", "n_short", "position_spread_m", "rotation_spread_rad", "gripper_label",
            "support", "source",
        }
        if not isinstance(d, Mapping):
            raise ValueError("a serialised target must be a mapping")
        unknown, missing = sorted(set(d) - keys), sorted(keys - set(d))
        if unknown or missing:
            raise ValueError(f"serialised target: unknown keys {unknown}, missing keys {missing}")
        if d["rule"] != RULE_NAME:
            raise ValueError(f"serialised target was made by rule {d['rule']!r}, this code implements {RULE_NAME!r} "
                             "(re-make the bundle's targets: causeway bundle BUNDLE --retarget)")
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
            gripper_label=str(d["gripper_label"]),
            support=float(d["support"]),
            source=(int(d["source"][0]), int(d["source"][1])),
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



def _candidates(dset: DemonstratedSet, distance: float) -> tuple[list[int], int]:
    """Step 1 of the rule: per demonstration, the index into ``dset`` of the first visited state at
    ``distance`` (m) or more from the segment's anchor; and how many never got that far."""
    picks, n_short = [], 0
    for demo in np.unique(dset.source[:, 0]):
        idx = np.flatnonzero(dset.source[:, 0] == demo)
        idx = idx[np.argsort(dset.source[idx, 1])]
        if dset.phase == OPEN_PHASE:
            idx = idx[::-1]  # from the contact state backwards
        d = np.linalg.norm(dset.relative_position[idx] - dset.relative_position[idx[0]], axis=1)
        far = np.flatnonzero(d >= distance)
        if far.size:
            picks.append(int(idx[far[0]]))
        else:
            picks.append(int(idx[int(np.argmax(d))]))
            n_short += 1
    return picks, n_short


def _roll_modulo_half_turn(R_star: np.ndarray, R: np.ndarray) -> float:
    """Signed roll of ``R`` relative to ``R_star`` (:func:`geometry.roll_offset`), the smaller of
    ``R`` and ``R @ HALF_TURN`` (the same grasp of a parallel gripper)."""
    a, b = roll_offset(R_star, R), roll_offset(R_star, R @ HALF_TURN)
    return a if abs(a) <= abs(b) else b


def _components(x_star, R_star, xs, Rs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position m, approach-axis rad, roll rad modulo the half-turn) of each state vs (x*, R*)."""
    pos = np.linalg.norm(xs - x_star, axis=1)
    axis = np.array([angle_between(R @ Z_AXIS, R_star @ Z_AXIS) for R in Rs])
    roll = np.array([_roll_modulo_half_turn(R_star, R) for R in Rs])
    return pos, axis, roll


def target_from_set(dset: DemonstratedSet, task: TaskSpec, tolerances: BasinTolerances,
                    rule: TargetRuleConfig) -> ReentryTarget:
    """T* of one task and gripper phase from its demonstrated set M_B (module docstring, steps
    1–3); raises :class:`TargetRuleError`, naming the task, when the set supports no T*."""
    if dset.task != task.name:
        raise ValueError(f"demonstrated set is of {dset.task!r}, not {task.name!r}")
    if dset.phase == CLOSED_PHASE and not task.has_grasp:
        raise ValueError(f"task {task.name!r} has no grasp, so no closed-phase target")
    distance = rule.approach_offset_m if dset.phase == OPEN_PHASE else rule.placement_offset_m
    picks, n_short = _candidates(dset, distance)
    where = f"task {task.name!r} ({dset.phase} phase)"
    if len(picks) < rule.min_demonstrations:
        raise TargetRuleError(f"{where}: {len(picks)} demonstrations, the T* rule needs at least "
                              f"{rule.min_demonstrations}")
    xs, Rs = dset.relative_position[picks], dset.rotation[picks]
    labels = [dset.gripper_labels[i] for i in picks]
    roll_scale = 0.5 * (tolerances.roll_positive_rad + tolerances.roll_negative_rad)
    cost = np.zeros(len(picks))
    for i in range(len(picks)):
        pos, axis, roll = _components(xs[i], Rs[i], xs, Rs)
        cost[i] = np.sum(np.sqrt((pos / tolerances.position_m) ** 2 + (axis / tolerances.approach_axis_rad) ** 2
                                 + (roll / roll_scale) ** 2))
    best = int(np.argmin(cost))
    pos, axis, roll = _components(xs[best], Rs[best], xs, Rs)
    inside = ((axis <= tolerances.approach_axis_rad) & (roll >= -tolerances.roll_negative_rad) & (roll <= tolerances.roll_positive_rad)
              & np.array([lab == labels[best] for lab in labels]))
    support = float(np.mean(inside))
    if support < rule.min_support:
        raise TargetRuleError(
            f"{where}: the demonstrations agree on no re-entry state — {support:.0%} of the {len(picks)} "
            f"candidates lie within tolerance of the best one (the rule needs {rule.min_support:.0%}); "
            f"orientation modes beyond the gripper's half-turn, or gripper states that differ (rotation "
            f"spread {float(np.sqrt(np.mean(axis ** 2 + roll ** 2))):.2f} rad)")
    src = dset.source[picks[best]]
    return ReentryTarget(
        task=task.name,
        phase=dset.phase,
        reference=dset.reference,
        offset=xs[best],
        rotation=Rs[best],
        rule=RULE_NAME,
        distance_m=distance,
        n_demonstrations=len(picks),
        n_short=n_short,
        position_spread_m=float(np.sqrt(np.mean(pos ** 2))),
        rotation_spread_rad=float(np.sqrt(np.mean(axis ** 2 + roll ** 2))),
        gripper_label=labels[best],
        support=support,
        source=(int(src[0]), int(src[1])),
    )


def extract_target(
    demos: Sequence[Demonstration],
    task: TaskSpec,
    phase: str,
    basin_config: BasinConfig,
    rule: TargetRuleConfig,
) -> ReentryTarget:
    """T* of ``task`` in gripper phase ``phase`` from demonstrations (via their M_B)."""
    if phase not in (OPEN_PHASE, CLOSED_PHASE):
        raise ValueError(f"phase must be {OPEN_PHASE!r} or {CLOSED_PHASE!r}, got {phase!r}")
    if phase == CLOSED_PHASE and not task.has_grasp:
        raise ValueError(f"task {task.name!r} has no grasp, so no closed-phase target")
    return target_from_set(demonstrated_set(demos, task, phase, basin_config), task, basin_config.tolerances, rule)


def extract_task_targets(
    demos: Sequence[Demonstration], task: TaskSpec, basin_config: BasinConfig, rule: TargetRuleConfig
) -> TaskTargets:
    """T* for every gripper phase the task has (open; plus closed for pick-and-place)."""
    phases = [OPEN_PHASE] + ([CLOSED_PHASE] if task.has_grasp else [])
    return TaskTargets(task.name, {ph: extract_target(demos, task, ph, basin_config, rule) for ph in phases})
