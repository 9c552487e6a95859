"""Engagement and handoff schedule of the write (paper Sec. IV-B), driven by proprioception only.

Phases (one policy step = one call of :meth:`EngagementSchedule.step`, 10 Hz):

* ``BARE``     — the write never engages: the instruction is unknown, or at the switch the hand
                 is already inside S_B(g) (:class:`causeway_core.state.EntryBasin`).
* ``RELEASE``  — only the gripper channel (gain α_g): entered at the switch when the gripper is
                 not open and the hand does not hold o_B (it holds o_A ≠ o_B, or is closed empty),
                 and whenever a closure happens outside the neighbourhood of T* (the re-open
                 branch). For a press task (no grasp: the button) a closed EMPTY hand is part of
                 its own demonstrations, so only a hand holding a named object is released there. Ends when the measured opening 1 − closure exceeds ḡ; the return then
                 resumes the phase it interrupted (PREPOINT at the switch).
* ``PREPOINT`` — position target p0 (Eq. 17), orientation target R*; position, approach-axis and
                 tapered roll channels (Eq. 15). Once p0 is reached and the axis aligned
                 (``prepoint_reached_m``, ``prepoint_axis_deg``; latched), the position target
                 switches to p* as soon as |r| < γ, or after N_γ further steps.
* ``APPROACH`` — position target p*; same channels. Entering the handoff neighbourhood of T*
                 starts the dwell.
* ``DWELL``    — at most N_d write steps, roll channel off (position + approach only); the next
                 step is HANDOFF. The dwell counts steps, whether or not the hand stays inside.
* ``HANDOFF``  — the write is off for good (absorbing).

Early handoff: in the open-gripper branch, the gripper closed around a non-empty grasp
(``GripperState.holding``) inside the neighbourhood of T* for ``early_handoff_steps`` (2)
consecutive steps ends the write at once. A closure (gripper not open) outside the
neighbourhood starts RELEASE instead; a closure inside that is not (yet) a grasp waits.

Closed-gripper branch: when the hand holds o_B at the switch (pick-and-place tasks), the
closed-phase T* (relative to d_B) is used and no release happens; since the hand is meant to
hold o_B throughout, early handoff does not apply there and the write ends after the dwell. If
o_B is lost on the way, the schedule falls back to the open branch (PREPOINT if the gripper is
open, else RELEASE).

T* follows its reference object (``p* = p_ref + offset``), except that in the open branch the
reference position is frozen at its last open-hand value while the fingers are closed, so that
grasping o_B does not carry T* away with the hand.

The schedule issues no motor command: each step returns which channels are active with which
gains, the current position target and R*, and the errors for the status topic. It is also what
keeps Eq. 16's two cases apart (gripper alone in RELEASE, position/orientation otherwise); only a
gain profile's options beyond the paper (:class:`causeway_core.config.GainProfile`: ``hold_open``
adds the gripper channel to the return, ``position_taper_m`` tapers α_p) change that.
The option ``handoff_inside`` changes what "inside the neighbourhood" means (T*'s gripper state as
well as its pose) and makes the dwell count steps inside, handing over only from inside.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from causeway_core.config import GainProfile, ScheduleConfig
from causeway_core.geometry import Z_AXIS, angle_between, channel_directions, roll_gain
from causeway_core.state import (
    CLOSED_PHASE,
    OPEN_PHASE,
    EntryBasin,
    GripperState,
    gripper_label,
    object_centric_state,
)
from causeway_core.targets import TaskTargets, in_neighbourhood, prepoint
from causeway_core.tasks import TaskSpec

__all__ = ["EngagementSchedule", "Phase", "ScheduleStep"]


class Phase(str, enum.Enum):
    """Schedule phases of Sec. IV-B (plus BARE: never engaged)."""

    BARE = "bare"
    RELEASE = "release"
    PREPOINT = "prepoint"
    APPROACH = "approach"
    DWELL = "dwell"
    HANDOFF = "handoff"


_ACTIVE = (Phase.PREPOINT, Phase.APPROACH, Phase.DWELL)


@dataclass(frozen=True)
class ScheduleStep:
    """What the schedule decided for one policy step.

    step                index of this call since the switch (0 = the switch step);
    phase, branch       the phase and gripper branch (OPEN_PHASE / CLOSED_PHASE; None if no task);
    gains               active channels → gain (zero gains left out; the roll gain is already
                        tapered by Eq. 15); empty ⇔ the write is off;
    position_target     target of the position channel (p0 in PREPOINT, p* in APPROACH/DWELL),
                        None when the position channel is off;
    orientation_target  R* (None without a target);
    p_star              the current world-frame p* (None without a target);
    e_p, e_perp, r      errors toward the reference target (p0 before the switch to p*, else p*)
                        and R*, world frame (m, rad); None without a target;
    in_neighbourhood    hand inside the handoff neighbourhood of T* (with ``handoff_inside``: in
                        T*'s gripper state too);
    reason              why this phase (for logs and the status topic).
    """

    step: int
    phase: Phase
    branch: str | None
    gains: Mapping[str, float]
    position_target: np.ndarray | None
    orientation_target: np.ndarray | None
    p_star: np.ndarray | None
    e_p: np.ndarray | None
    e_perp: np.ndarray | None
    r: float | None
    in_neighbourhood: bool
    reason: str

    @property
    def write_active(self) -> bool:
        return bool(self.gains)


class EngagementSchedule:
    """The Sec. IV-B state machine for one instruction switch (make a new one per switch).

    ``task`` None (unknown instruction) or ``targets`` None gives a schedule that stays BARE.
    ``basin`` (the task's S_B(g)) is used for the "already inside at the switch" test; pass None
    to skip that test.
    """

    def __init__(
        self,
        task: TaskSpec | None,
        targets: TaskTargets | None,
        gains: GainProfile,
        config: ScheduleConfig,
        basin: EntryBasin | None = None,
    ):
        if task is not None and targets is not None:
            if targets.task != task.name:
                raise ValueError(f"targets are for {targets.task!r}, task is {task.name!r}")
            if task.has_grasp and CLOSED_PHASE not in targets.targets:
                raise ValueError(f"pick-and-place task {task.name!r} needs a closed-phase target")
        if basin is not None and task is not None and basin.task.name != task.name:
            raise ValueError(f"basin is for {basin.task.name!r}, task is {task.name!r}")
        self.task = task
        self.targets = targets
        self.gain_profile = gains
        self.config = config
        self.basin = basin
        self._step = 0
        self._phase: Phase | None = None
        self._branch: str | None = None
        self._reason = ""
        self._resume = Phase.PREPOINT
        self._prepoint_reached = False
        self._gamma_steps = 0
        self._dwell_steps = 0
        self._dwell_started = False
        self._grasp_steps = 0
        self._latched: dict[str, np.ndarray] = {}

    @property
    def phase(self) -> Phase | None:
        """Current phase (None before the first step)."""
        return self._phase

    # ----------------------------------------------------------------------------------------

    def _target_pose(self, g: GripperState, objects) -> tuple[np.ndarray, np.ndarray]:
        """World (p*, R*) of the current branch's target.

        The reference position is tracked while the hand is open; once the fingers close in the
        open branch, the last open-hand position is held, so an object being picked up does not
        drag T* (and the neighbourhood) along with the hand.
        """
        target = self.targets[self._branch]
        ref = target.reference
        if ref not in objects:
            raise KeyError(f"schedule needs the pose of {ref!r}; have {sorted(objects)}")
        if self._branch == CLOSED_PHASE or g.is_open or ref not in self._latched:
            self._latched[ref] = np.array(objects[ref], dtype=float)
        return target.world_pose({ref: self._latched[ref]})

    def _release_needed(self, g: GripperState) -> bool:
        """Open the hand first? When it holds o_A ≠ o_B (Sec. IV-B: a grasp with a named object
        in the hand), and — for a pick-and-place target — when it is closed at all (a premature
        grasp). A press task's own demonstrations close the empty hand (the closed fingertips
        press), so for it a closed hand with no object in it is a demonstrated state, not a reason
        to release: fingers that lag a fluctuating close command read as a stalled grasp
        (``GripperState.holding``) with nothing within reach of the TCP."""
        assert self.task is not None
        if g.is_open:
            return False
        return self.task.has_grasp or (g.holding and g.held_object is not None)

    def _holds_open_on_return(self) -> bool:
        """The ``hold_open`` option applies: the open branch toward a T* whose demonstrated hand is
        open (T* lies ``approach_offset_m`` before contact, so a closure there is premature)."""
        assert self.targets is not None
        return self._branch == OPEN_PHASE and self.targets[OPEN_PHASE].gripper_label == "open"

    def _inside(self, pose_inside: bool, g: GripperState) -> bool:
        """Inside the handoff neighbourhood of T*: the pose test; with the ``handoff_inside``
        option, also T*'s demonstrated gripper state (the discrete g of ξ)."""
        if not (pose_inside and self.gain_profile.handoff_inside):
            return pose_inside
        return gripper_label(g) == self.targets[self._branch].gripper_label

    def _holds_target_object(self, g: GripperState) -> bool:
        assert self.task is not None
        return self.task.has_grasp and g.holding and g.held_object == self.task.manipulated_object

    def _enter(self, phase: Phase, reason: str, *, resume: bool = False) -> None:
        """Enter ``phase``; a resumed phase (after a re-open) keeps its counters."""
        self._phase = phase
        self._reason = reason
        if resume:
            return
        if phase is Phase.DWELL and not (self._dwell_started and self.gain_profile.handoff_inside):
            self._dwell_steps = 0  # handoff_inside: a re-entry resumes the count of steps inside
            self._dwell_started = True
        if phase is Phase.PREPOINT:
            self._prepoint_reached = False
            self._gamma_steps = 0

    def _switch(self, p, R, g: GripperState, objects) -> None:
        if self.task is None or self.targets is None:
            self._enter(Phase.BARE, "unknown instruction" if self.task is None else "no target for task")
            return
        if self.basin is not None:
            check = self.basin.contains(object_centric_state(self.task, p, R, g, objects))
            if check.inside:
                self._branch = check.phase
                self._enter(Phase.BARE, "hand already inside S_B(g) at the switch")
                return
        if self._holds_target_object(g):
            self._branch = CLOSED_PHASE
            self._enter(Phase.PREPOINT, "holding o_B: closed-gripper branch")
        elif self._release_needed(g):
            self._branch = OPEN_PHASE
            self._resume = Phase.PREPOINT
            self._enter(Phase.RELEASE, "gripper not open at the switch (holding o_A or closed)")
        else:
            self._branch = OPEN_PHASE
            self._enter(Phase.PREPOINT, "switch: drive to T0")

    def step(
        self,
        p,
        R,
        gripper: GripperState,
        object_positions: Mapping[str, Sequence[float]],
    ) -> ScheduleStep:
        """Advance one policy step from the current TCP pose (``p`` [m], ``R``; ``link_base``),
        the gripper state and the named object positions; return this step's decision."""
        cfg = self.config
        p = np.asarray(p, dtype=float)
        R = np.asarray(R, dtype=float)
        if self._phase is None:
            self._switch(p, R, gripper, object_positions)

        if self.targets is None or self._branch is None:
            return self._output(Phase(self._phase), None, None, None, False, p, R)

        for _ in range(6):  # transitions may chain within one step (e.g. RELEASE → PREPOINT)
            p_star, R_star = self._target_pose(gripper, object_positions)
            pose_nb = in_neighbourhood(p, R, p_star, R_star, cfg.neighbourhood)
            nb = self._inside(pose_nb, gripper)
            phase = self._phase
            if phase in (Phase.BARE, Phase.HANDOFF):
                break
            if phase is Phase.RELEASE:
                if 1.0 - gripper.closure > cfg.release_opening:
                    self._enter(self._resume, f"released (opening > {cfg.release_opening})", resume=True)
                    continue
                break
            # Active return phases.
            if self._branch == CLOSED_PHASE:
                if not self._holds_target_object(gripper):
                    self._branch = OPEN_PHASE
                    if gripper.is_open:
                        self._enter(Phase.PREPOINT, "o_B lost: open branch")
                    else:
                        self._resume = Phase.PREPOINT
                        self._prepoint_reached = False  # new branch, new target: start over
                        self._gamma_steps = 0
                        self._enter(Phase.RELEASE, "o_B lost with the gripper closed: release")
                    continue
            elif not gripper.is_open:
                if pose_nb and gripper.holding:
                    self._grasp_steps += 1
                    if self._grasp_steps >= cfg.early_handoff_steps:
                        self._enter(Phase.HANDOFF, "early handoff: non-empty grasp inside the neighbourhood")
                        break
                elif not nb and self._release_needed(gripper):
                    self._grasp_steps = 0
                    self._resume = phase
                    self._enter(Phase.RELEASE, "closure outside the neighbourhood: re-open")
                    continue
                else:
                    self._grasp_steps = 0
            else:
                self._grasp_steps = 0

            if phase is Phase.PREPOINT:
                p0 = prepoint(p_star, R_star, cfg.prepoint_distance_m)
                if not self._prepoint_reached:
                    axis_err = angle_between(R @ Z_AXIS, R_star @ Z_AXIS)
                    if np.linalg.norm(p - p0) <= cfg.prepoint_reached_m and axis_err <= cfg.prepoint_axis_rad:
                        self._prepoint_reached = True
                        self._gamma_steps = 0
                if self._prepoint_reached:
                    r = channel_directions(p0, R_star, p, R).r
                    if abs(r) < cfg.gamma_rad:
                        self._enter(Phase.APPROACH, "p0 reached and |r| < gamma: target p*")
                        continue
                    if self._gamma_steps > cfg.n_gamma:  # N_γ further PREPOINT steps done
                        self._enter(Phase.APPROACH, "p0 reached, N_gamma steps elapsed: target p*")
                        continue
                    self._gamma_steps += 1
                break
            if phase is Phase.APPROACH:
                if nb:
                    self._enter(Phase.DWELL, "entered the neighbourhood of T*: dwell")
                    continue
                break
            if phase is Phase.DWELL:
                if self.gain_profile.handoff_inside and not nb:
                    self._enter(Phase.APPROACH, "left the neighbourhood during the dwell: approach again")
                    break
                if self._dwell_steps >= cfg.n_dwell:
                    self._enter(Phase.HANDOFF, f"dwell of N_d={cfg.n_dwell} steps done")
                    break
                self._dwell_steps += 1
                break
        else:  # pragma: no cover - the transition graph has no cycle this long
            raise RuntimeError("schedule transitions did not settle")

        p_star, R_star = self._target_pose(gripper, object_positions)
        nb = self._inside(in_neighbourhood(p, R, p_star, R_star, cfg.neighbourhood), gripper)
        before_pstar = self._phase in (Phase.RELEASE, Phase.PREPOINT)
        ref = prepoint(p_star, R_star, cfg.prepoint_distance_m) if before_pstar else p_star
        return self._output(Phase(self._phase), ref, R_star, p_star, nb, p, R)

    # ----------------------------------------------------------------------------------------

    def _output(self, phase, ref, R_star, p_star, nb, p, R) -> ScheduleStep:
        gp = self.gain_profile
        cfg = self.config
        e_p = e_perp = r = None
        if ref is not None:
            d = channel_directions(ref, R_star, p, R)
            e_p, e_perp, r = d.e_p, d.e_perp, d.r
        gains: dict[str, float] = {}
        if phase is Phase.RELEASE:
            gains["gripper"] = gp.gripper
        elif phase in _ACTIVE:
            gains["position"] = gp.position
            if gp.position_taper_m > 0 and e_p is not None:  # option: tapered like Eq. 15
                gains["position"] = gp.position * min(1.0, float(np.linalg.norm(e_p)) / gp.position_taper_m)
            gains["approach"] = gp.approach
            if phase is not Phase.DWELL:
                gains["roll"] = roll_gain(r, gp.roll_max, cfg.roll_kappa_rad, cfg.roll_deadband_rad)
            if gp.hold_open and self._holds_open_on_return():  # option: oppose premature closures
                gains["gripper"] = gp.gripper
        gains = {c: float(v) for c, v in gains.items() if v > 0.0 and math.isfinite(v)}
        position_target = np.array(ref) if (phase in _ACTIVE and ref is not None) else None
        out = ScheduleStep(
            step=self._step,
            phase=phase,
            branch=self._branch,
            gains=MappingProxyType(gains),
            position_target=position_target,
            orientation_target=None if R_star is None else np.array(R_star),
            p_star=None if p_star is None else np.array(p_star),
            e_p=e_p,
            e_perp=e_perp,
            r=r,
            in_neighbourhood=bool(nb),
            reason=self._reason,
        )
        self._step += 1
        return out
