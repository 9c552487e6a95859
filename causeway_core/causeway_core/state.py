"""Object-centric state, demonstrated state sets and entry basins (paper Sec. III-B, Eq. 2-3).

* :func:`gripper_state` — the discrete gripper state g read from the measured closure
  (``drive_joint / 0.85``) and the commanded closure, including "holding a non-empty grasp" and
  which named object is held.
* :func:`object_centric_state` — ξ^B = (p_EE − p_{r_B}, R_EE, g) of Eq. 2, with the reference
  r_B = o_B before the grasp and d_B once o_B is held.
* :class:`Demonstration`, :func:`contact_step`, :func:`grasp_completion_step`,
  :func:`demonstrated_set` — the per-phase demonstrated sets M_B.
* :class:`EntryBasin` — S_B(g), the component-wise tolerance expansion of M_B, with a membership
  test that says which components fail; :func:`executable_set` — F(s) of Eq. 3.

Frames: world = ``link_base``; positions in m, angles in rad; the EE is the TCP and its approach
axis is ẑ_w = R @ [0, 0, 1]. Closures are 0 (open) … 1 (closed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from causeway_core.config import BasinConfig, BasinTolerances, GripperThresholds
from causeway_core.geometry import Z_AXIS, _rot, _vec3, so3_log_batch
from causeway_core.tasks import TaskLibrary, TaskSpec

__all__ = [
    "CLOSED_PHASE",
    "DRIVE_JOINT_CLOSED",
    "OPEN_PHASE",
    "BasinCheck",
    "DemonstratedSet",
    "Demonstration",
    "EntryBasin",
    "GripperState",
    "ObjectCentricState",
    "closure_from_drive_joint",
    "contact_step",
    "demonstrated_set",
    "executable_set",
    "grasp_completion_step",
    "gripper_label",
    "gripper_state",
    "held_object",
    "object_centric_state",
    "task_reference",
]

#: ``drive_joint`` position (rad) of the fully closed xArm gripper; closure = drive_joint / this.
DRIVE_JOINT_CLOSED = 0.85
#: Gripper phases of S_B(g): approach with the gripper open / start of placement holding o_B.
OPEN_PHASE = "open"
CLOSED_PHASE = "closed"
#: Basin components, in reporting order.
COMPONENTS = ("position", "approach", "roll", "gripper")


# --------------------------------------------------------------------------------------------
# Gripper state
# --------------------------------------------------------------------------------------------


def closure_from_drive_joint(drive_joint: float) -> float:
    """Measured closure ``drive_joint / 0.85`` clipped to [0, 1]; values far outside the joint's
    range (< −0.05 or > 0.95 rad) are rejected as a wrong joint or unit."""
    d = float(drive_joint)
    if not math.isfinite(d) or d < -0.05 or d > 0.95:
        raise ValueError(f"drive_joint must be a finite angle in [0, 0.85] rad, got {drive_joint!r}")
    return min(1.0, max(0.0, d / DRIVE_JOINT_CLOSED))


@dataclass(frozen=True)
class GripperState:
    """Discrete gripper state g (Sec. III-B: "gripper state is discrete").

    closure     measured closure in [0, 1];
    command     commanded closure in [0, 1];
    is_open     measured closure ≤ ``open_max_closure`` and nothing held;
    holding     a close command whose fingers stopped short of ``full_closure_min``: something is
                in the hand (a non-empty grasp);
    held_object name of the nearest named object within ``hold_radius_m`` of the TCP when
                ``holding`` (None if none is that close or no object poses were given).
    """

    closure: float
    command: float
    is_open: bool
    holding: bool
    held_object: str | None = None


def held_object(
    tcp_position, object_positions: Mapping[str, Sequence[float]], radius_m: float
) -> str | None:
    """Nearest named object to the TCP within ``radius_m`` (m), else None."""
    p = _vec3(tcp_position, "tcp_position")
    best, best_d = None, float("inf")
    for name, pos in object_positions.items():
        d = float(np.linalg.norm(_vec3(pos, f"object_positions[{name!r}]") - p))
        if d < best_d:
            best, best_d = name, d
    return best if best_d <= radius_m else None


def gripper_state(
    closure: float,
    command: float,
    thresholds: GripperThresholds,
    *,
    previous_closure: float | None = None,
    tcp_position=None,
    object_positions: Mapping[str, Sequence[float]] | None = None,
) -> GripperState:
    """Classify the gripper from measured and commanded closure (both in [0, 1]).

    holding ⇔ command ≥ ``command_closed_min`` ∧ ``open_max_closure`` < closure <
    command − (1 − ``full_closure_min``) ∧ (if ``previous_closure`` is given) |closure −
    previous| ≤ ``stall_tolerance`` — i.e. the fingers were told to close and stopped well short
    of where they were told to go. Without ``previous_closure`` a closing gripper passing through mid-stroke is briefly
    read as holding; callers that have the previous step's closure should pass it.
    """
    for name, value in (("closure", closure), ("command", command)):
        if not math.isfinite(float(value)) or not -1e-6 <= float(value) <= 1.0 + 1e-6:
            raise ValueError(f"gripper {name} must be in [0, 1], got {value!r}")
    c = min(1.0, max(0.0, float(closure)))
    cmd = min(1.0, max(0.0, float(command)))
    # Blocked: the fingers stopped more than (1 − full_closure_min) short of the COMMANDED closure
    # (for a full close command: below full_closure_min). A partial close command that the
    # fingers simply reached (an imitation policy's 0.6, say) is not a grasp.
    short_of = cmd - (1.0 - thresholds.full_closure_min)
    holding = cmd >= thresholds.command_closed_min and thresholds.open_max_closure < c < short_of
    if holding and previous_closure is not None:
        holding = abs(c - float(previous_closure)) <= thresholds.stall_tolerance
    name = None
    if holding and tcp_position is not None and object_positions:
        name = held_object(tcp_position, object_positions, thresholds.hold_radius_m)
    return GripperState(
        closure=c,
        command=cmd,
        is_open=(not holding) and c <= thresholds.open_max_closure,
        holding=holding,
        held_object=name,
    )


def gripper_label(g: GripperState) -> str:
    """The discrete gripper component of ξ: ``"open"``, ``"closed_empty"`` or ``"holding:<obj>"``
    (``"holding:?"`` when the held object is unknown)."""
    if g.holding:
        return f"holding:{g.held_object or '?'}"
    return "open" if g.is_open else "closed_empty"


# --------------------------------------------------------------------------------------------
# Object-centric state (Eq. 2)
# --------------------------------------------------------------------------------------------


def task_reference(task: TaskSpec, gripper: GripperState) -> str:
    """r_B of Eq. 2: d_B once o_B is held (pick-and-place tasks), otherwise o_B."""
    if task.has_grasp and gripper.holding and gripper.held_object == task.manipulated_object:
        return task.destination  # type: ignore[return-value]
    return task.manipulated_object


@dataclass(frozen=True)
class ObjectCentricState:
    """ξ^B = (p_EE − p_{r_B}, R_EE, g) of Eq. 2 for task ``task``.

    ``phase`` selects the branch of S_B(g): CLOSED_PHASE when the hand holds o_B, else OPEN_PHASE.
    """

    task: str
    reference: str
    relative_position: np.ndarray
    rotation: np.ndarray
    gripper: GripperState
    phase: str

    @property
    def approach_axis(self) -> np.ndarray:
        return self.rotation @ Z_AXIS


def object_centric_state(
    task: TaskSpec,
    p_ee,
    R_ee,
    gripper: GripperState,
    object_positions: Mapping[str, Sequence[float]],
) -> ObjectCentricState:
    """Eq. 2 for task ``task`` at TCP pose (``p_ee`` [m], ``R_ee``), both in ``link_base``."""
    p = _vec3(p_ee, "p_ee")
    R = _rot(R_ee, "R_ee")
    ref = task_reference(task, gripper)
    if ref not in object_positions:
        raise KeyError(f"task {task.name!r} needs the pose of {ref!r}; have {sorted(object_positions)}")
    rel = p - _vec3(object_positions[ref], f"object_positions[{ref!r}]")
    phase = CLOSED_PHASE if ref != task.manipulated_object else OPEN_PHASE
    return ObjectCentricState(task.name, ref, rel, R, gripper, phase)


# --------------------------------------------------------------------------------------------
# Demonstrations and demonstrated sets M_B
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Demonstration:
    """One demonstration of task ``task`` at the policy rate (10 Hz), world frame.

    ee_pos [T, 3] (m, TCP), ee_rot [T, 3, 3], gripper [T] measured closure 0..1,
    gripper_cmd [T] commanded closure 0..1, object_pos {name: [T, 3]} (m).
    """

    task: str
    ee_pos: np.ndarray
    ee_rot: np.ndarray
    gripper: np.ndarray
    gripper_cmd: np.ndarray
    object_pos: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pos = np.asarray(self.ee_pos, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
            raise ValueError(f"Demonstration.ee_pos must be [T, 3], got {pos.shape}")
        T = pos.shape[0]
        rot = np.asarray(self.ee_rot, dtype=float)
        if rot.shape != (T, 3, 3):
            raise ValueError(f"Demonstration.ee_rot must be [{T}, 3, 3], got {rot.shape}")
        orth = np.max(np.abs(np.einsum("tji,tjk->tik", rot, rot) - np.eye(3)))
        if orth > 1e-4 or np.any(np.linalg.det(rot) < 0):
            raise ValueError(f"Demonstration.ee_rot holds non-rotations (max |RᵀR − I| = {orth:.2e})")
        grip = np.asarray(self.gripper, dtype=float)
        cmd = np.asarray(self.gripper_cmd, dtype=float)
        for name, arr in (("gripper", grip), ("gripper_cmd", cmd)):
            if arr.shape != (T,):
                raise ValueError(f"Demonstration.{name} must be [{T}], got {arr.shape}")
            if np.any(arr < -1e-6) or np.any(arr > 1 + 1e-6):
                raise ValueError(f"Demonstration.{name} must be closures in [0, 1]")
        objs = {}
        for name, arr in dict(self.object_pos).items():
            a = np.asarray(arr, dtype=float)
            if a.shape != (T, 3):
                raise ValueError(f"Demonstration.object_pos[{name!r}] must be [{T}, 3], got {a.shape}")
            objs[str(name)] = a
        for name, arr in (("ee_pos", pos), ("ee_rot", rot), ("gripper", grip), ("gripper_cmd", cmd)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"Demonstration.{name} must be finite")
        if not all(np.all(np.isfinite(a)) for a in objs.values()):
            raise ValueError("Demonstration.object_pos must be finite")
        object.__setattr__(self, "ee_pos", pos)
        object.__setattr__(self, "ee_rot", rot)
        object.__setattr__(self, "gripper", np.clip(grip, 0.0, 1.0))
        object.__setattr__(self, "gripper_cmd", np.clip(cmd, 0.0, 1.0))
        object.__setattr__(self, "object_pos", objs)

    @property
    def length(self) -> int:
        return int(self.ee_pos.shape[0])

    def objects_at(self, t: int) -> dict[str, np.ndarray]:
        return {name: arr[t] for name, arr in self.object_pos.items()}

    def gripper_at(self, t: int, thresholds: GripperThresholds) -> GripperState:
        prev = float(self.gripper[t - 1]) if t > 0 else None
        return gripper_state(
            float(self.gripper[t]),
            float(self.gripper_cmd[t]),
            thresholds,
            previous_closure=prev,
            tcp_position=self.ee_pos[t],
            object_positions=self.objects_at(t),
        )


def _require_object(demo: Demonstration, name: str, index: int) -> np.ndarray:
    if name not in demo.object_pos:
        raise KeyError(f"demonstration {index} of {demo.task!r} has no pose for object {name!r}")
    return demo.object_pos[name]


def contact_step(demo: Demonstration, task: TaskSpec, thresholds: GripperThresholds, index: int = 0) -> int:
    """First contact of the approach (Sec. III-B "approach segment up to first contact").

    Pick-and-place: the first step whose gripper command closes (≥ ``command_closed_min``).
    Tasks without a grasp (e.g. the button): the step of minimum TCP–o_B distance.
    ``index`` only labels error messages.
    """
    if task.has_grasp:
        closing = np.flatnonzero(demo.gripper_cmd >= thresholds.command_closed_min)
        if closing.size == 0:
            raise ValueError(f"demonstration {index} of {task.name!r} never closes the gripper")
        return int(closing[0])
    obj = _require_object(demo, task.manipulated_object, index)
    return int(np.argmin(np.linalg.norm(demo.ee_pos - obj, axis=1)))


def grasp_completion_step(
    demo: Demonstration, task: TaskSpec, thresholds: GripperThresholds, index: int = 0
) -> int:
    """First step at or after contact where the gripper holds o_B (:func:`gripper_state` with the
    previous step's closure, so the fingers must have stopped). Raises if it never does."""
    if not task.has_grasp:
        raise ValueError(f"task {task.name!r} has no grasp")
    _require_object(demo, task.manipulated_object, index)
    for t in range(contact_step(demo, task, thresholds, index), demo.length):
        g = demo.gripper_at(t, thresholds)
        if g.holding and g.held_object == task.manipulated_object:
            return t
    raise ValueError(f"demonstration {index} of {task.name!r} never completes a grasp of {task.manipulated_object!r}")


def placement_segment(
    demo: Demonstration, task: TaskSpec, thresholds: GripperThresholds, placement_steps: int, index: int = 0
) -> range:
    """Steps of the start of the placement segment (Sec. III-B, the closed phase of M_B): from
    :func:`grasp_completion_step` for at most ``placement_steps`` steps, ending early where the
    gripper command opens (fewer if the demonstration ends). May be empty."""
    t0 = grasp_completion_step(demo, task, thresholds, index)
    t1 = min(demo.length, t0 + placement_steps)
    opens = np.flatnonzero(demo.gripper_cmd[t0:t1] < thresholds.command_closed_min)
    if opens.size:
        t1 = t0 + int(opens[0])
    return range(t0, t1)


@dataclass(frozen=True)
class DemonstratedSet:
    """M_B restricted to one gripper phase: M demonstrated states ξ^B (Eq. 2).

    relative_position [M, 3] = p_EE − p_{r_B} (m); rotation [M, 3, 3]; gripper_labels [M]
    (:func:`gripper_label`); source [M, 2] = (demonstration index, step).
    """

    task: str
    phase: str
    reference: str
    relative_position: np.ndarray
    rotation: np.ndarray
    gripper_labels: tuple[str, ...]
    source: np.ndarray

    def __post_init__(self) -> None:
        m = self.relative_position.shape[0]
        if m == 0:
            raise ValueError(f"demonstrated set of {self.task!r} ({self.phase}) is empty")
        if self.rotation.shape != (m, 3, 3) or len(self.gripper_labels) != m or self.source.shape != (m, 2):
            raise ValueError("DemonstratedSet arrays disagree in length")

    def __len__(self) -> int:
        return int(self.relative_position.shape[0])


def demonstrated_set(
    demos: Sequence[Demonstration], task: TaskSpec, phase: str, config: BasinConfig
) -> DemonstratedSet:
    """The demonstrated states of ``task`` in gripper phase ``phase`` (Sec. III-B).

    OPEN_PHASE: steps 0 … :func:`contact_step` (inclusive) of every demonstration, relative to
    o_B. CLOSED_PHASE (pick-and-place only): the start of the placement segment — from
    :func:`grasp_completion_step` for ``placement_steps`` steps (fewer if the demonstration
    ends or the gripper command opens first), relative to d_B.
    """
    if phase not in (OPEN_PHASE, CLOSED_PHASE):
        raise ValueError(f"phase must be {OPEN_PHASE!r} or {CLOSED_PHASE!r}, got {phase!r}")
    if not demos:
        raise ValueError(f"no demonstrations of task {task.name!r}")
    th = config.gripper
    rel, rot, labels, source = [], [], [], []
    for i, demo in enumerate(demos):
        if demo.task != task.name:
            raise ValueError(f"demonstration {i} is of task {demo.task!r}, not {task.name!r}")
        if phase == OPEN_PHASE:
            ref = task.manipulated_object
            steps = range(0, contact_step(demo, task, th, i) + 1)
        else:
            if not task.has_grasp:
                raise ValueError(f"task {task.name!r} has no grasp, so no closed phase")
            ref = task.destination
            steps = placement_segment(demo, task, th, config.demonstrated_set.placement_steps, i)
        ref_pos = _require_object(demo, ref, i)
        for t in steps:
            rel.append(demo.ee_pos[t] - ref_pos[t])
            rot.append(demo.ee_rot[t])
            labels.append(gripper_label(demo.gripper_at(t, th)))
            source.append((i, t))
    return DemonstratedSet(
        task=task.name,
        phase=phase,
        reference=ref,
        relative_position=np.asarray(rel, dtype=float).reshape(-1, 3),
        rotation=np.asarray(rot, dtype=float).reshape(-1, 3, 3),
        gripper_labels=tuple(labels),
        source=np.asarray(source, dtype=int).reshape(-1, 2),
    )


# --------------------------------------------------------------------------------------------
# Entry basin S_B(g) and the executable set F(s)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BasinCheck:
    """Result of an entry-basin membership test.

    inside           ξ^B ∈ S_B(g);
    phase            the branch tested (OPEN_PHASE / CLOSED_PHASE);
    failing          components failing at the best-matching demonstrated state (empty if
                     inside); names from ("position", "approach", "roll", "gripper");
    nearest          index into the phase's DemonstratedSet of that best match (-1 if none);
    position_error_m, approach_axis_error_rad, roll_offset_rad, gripper_label:
                     the component values against that best match.
    """

    inside: bool
    phase: str
    failing: tuple[str, ...]
    nearest: int
    position_error_m: float
    approach_axis_error_rad: float
    roll_offset_rad: float
    gripper_label: str


class EntryBasin:
    """S_B(g): component-wise tolerance expansion of the demonstrated set M_B (Sec. III-B).

    Exact semantic: ξ = (x, R, g) ∈ S_B(g) iff there is ONE demonstrated state (x_m, R_m, g_m)
    of the phase selected by g (closed phase iff the hand holds o_B) such that all four
    components are within tolerance of it simultaneously:

    * position   |x − x_m| ≤ position_m (x = p_EE − p_{r_B});
    * approach   angle(R ẑ, R_m ẑ) ≤ approach_axis (rad);
    * roll       −roll_negative ≤ ρ ≤ roll_positive, ρ = :func:`geometry.roll_offset` (R_m, R):
                 the signed roll of the hand away from the demonstrated orientation about its
                 approach axis;
    * gripper    discrete: gripper_label(g) == g_m.

    S_B(g) is thus the union over demonstrated states of one tolerance box each (not the looser
    product of per-component unions).
    """

    def __init__(
        self,
        task: TaskSpec,
        sets: Mapping[str, DemonstratedSet],
        tolerances: BasinTolerances,
    ):
        for phase, s in sets.items():
            if phase not in (OPEN_PHASE, CLOSED_PHASE) or s.phase != phase or s.task != task.name:
                raise ValueError(f"demonstrated set {phase!r} does not belong to {task.name!r}/{phase!r}")
        if OPEN_PHASE not in sets:
            raise ValueError(f"entry basin of {task.name!r} needs an open-phase demonstrated set")
        self.task = task
        self.sets = dict(sets)
        self.tolerances = tolerances
        self._axes = {ph: np.einsum("mij,j->mi", s.rotation, Z_AXIS) for ph, s in self.sets.items()}

    @classmethod
    def from_demonstrations(
        cls, demos: Sequence[Demonstration], task: TaskSpec, config: BasinConfig
    ) -> "EntryBasin":
        sets = {OPEN_PHASE: demonstrated_set(demos, task, OPEN_PHASE, config)}
        if task.has_grasp:
            sets[CLOSED_PHASE] = demonstrated_set(demos, task, CLOSED_PHASE, config)
        return cls(task, sets, config.tolerances)

    def contains(self, xi: ObjectCentricState) -> BasinCheck:
        """Membership test ξ^B ∈ S_B(g) (see the class docstring for the exact semantic)."""
        if xi.task != self.task.name:
            raise ValueError(f"state is for task {xi.task!r}, basin for {self.task.name!r}")
        label = gripper_label(xi.gripper)
        s = self.sets.get(xi.phase)
        if s is None:
            return BasinCheck(False, xi.phase, ("gripper",), -1, math.nan, math.nan, math.nan, label)
        tol = self.tolerances
        pos_err = np.linalg.norm(s.relative_position - xi.relative_position, axis=1)
        z = xi.rotation @ Z_AXIS
        axes = self._axes[xi.phase]
        axis_err = np.arctan2(np.linalg.norm(np.cross(axes, z), axis=1), axes @ z)
        # ρ_m = −(log(R_m Rᵀ)^∨ · ẑ_w): roll of R relative to R_m about the current axis.
        rel = np.einsum("mij,kj->mik", s.rotation, xi.rotation)
        roll = -(so3_log_batch(rel) @ z)
        grip_ok = np.array([g == label for g in s.gripper_labels])
        ok = np.stack(
            [
                pos_err <= tol.position_m,
                axis_err <= tol.approach_axis_rad,
                (roll >= -tol.roll_negative_rad) & (roll <= tol.roll_positive_rad),
                grip_ok,
            ],
            axis=1,
        )
        n_fail = (~ok).sum(axis=1)
        roll_scale = np.where(roll >= 0, max(tol.roll_positive_rad, 1e-9), max(tol.roll_negative_rad, 1e-9))
        closeness = pos_err / tol.position_m + axis_err / tol.approach_axis_rad + np.abs(roll) / roll_scale
        best = int(np.lexsort((closeness, n_fail))[0])
        failing = tuple(c for c, good in zip(COMPONENTS, ok[best]) if not good)
        return BasinCheck(
            inside=not failing,
            phase=xi.phase,
            failing=failing,
            nearest=best,
            position_error_m=float(pos_err[best]),
            approach_axis_error_rad=float(axis_err[best]),
            roll_offset_rad=float(roll[best]),
            gripper_label=label,
        )


def executable_set(
    basins: Mapping[str, EntryBasin],
    library: TaskLibrary,
    p_ee,
    R_ee,
    gripper: GripperState,
    object_positions: Mapping[str, Sequence[float]],
) -> tuple[str, ...]:
    """F(s) = {ℓ : ξ^ℓ(s) ∈ M_ℓ} (Eq. 3), task names in library order.

    M_ℓ is a finite set of sampled states, so membership is tested against its tolerance
    expansion S_ℓ(g) (:class:`EntryBasin`), as the paper does when it operationalises F(s).
    Gripper-phase compatibility is enforced by the gripper component of ξ; no separate phase
    condition is applied (Sec. III-B).
    """
    out = []
    for name in library:
        if name not in basins:
            continue
        task = library[name]
        xi = object_centric_state(task, p_ee, R_ee, gripper, object_positions)
        if basins[name].contains(xi).inside:
            out.append(name)
    return tuple(out)
