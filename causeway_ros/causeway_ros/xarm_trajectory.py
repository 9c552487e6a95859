"""JointTrajectoryController semantics for the xarm_driver (no ROS): what the driver does with a
JointTrajectory received on a controller's topic.

:class:`TrajectoryChannel` — one controller's JointTrajectoryController (JTC) semantics: JTC's
acceptance rules (:mod:`causeway_core.jtc`: all the controller's joints, at least one point — an
empty trajectory is rejected as Jazzy's JTC does —, strictly increasing times, ...) plus the joint
limits, and a rejected message changes nothing (the motion in progress continues); a trajectory's
``time_from_start`` counts from its ``header.stamp``, or from its receipt when the stamp is 0;
positions are interpolated linearly between points (JTC with positions only), starting from the
channel's current setpoint; a newer trajectory replaces the old one; holding is a one-point
trajectory at the measured joints; a motion still in progress (its last point not yet reached, by
time or by the arm) with no new trajectory for ``stale_command_s`` is abandoned (hold): the
producer died or stalled. So ``stale_command_s`` must exceed the producer's period (policy_node:
0.1 s) and bounds how long one unrefreshed trajectory may run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from causeway_core.jtc import TrajectoryRejected, validate

ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")


@dataclass
class _ActiveTrajectory:
    knot_times: np.ndarray  # (K,) absolute [s], strictly increasing: [the receipt,] when each point is due
    knot_positions: np.ndarray  # (K, n): [the setpoint at receipt,] the points

    @property
    def t_end(self) -> float:
        return float(self.knot_times[-1])

    def sample(self, now: float) -> np.ndarray:
        times, pos = self.knot_times, self.knot_positions
        if now >= times[-1]:
            return pos[-1].copy()
        i = int(np.searchsorted(times, now, side="right"))  # the next knot due
        if i == 0:
            return pos[0].copy()
        w = (now - times[i - 1]) / (times[i] - times[i - 1])
        return (1.0 - w) * pos[i - 1] + w * pos[i]


class TrajectoryChannel:
    """JointTrajectoryController semantics for one set of joints (positions only, linear interpolation).

    ``accept`` takes a trajectory (joint names in any order, points as (positions, time_from_start)
    or (positions, time_from_start, velocities)) received at ``now``, checked by JTC's rules
    (:mod:`causeway_core.jtc`) and the joint limits. Point k is due at ``start_time +
    time_from_start[k]`` (``start_time``: the message's non-zero header.stamp on this clock; None =
    the receipt); the motion runs from ``start`` (the current setpoint) at receipt. A rejected
    message raises TrajectoryRejected and changes nothing: the motion in progress continues (JTC).
    ``sample(now)`` is the setpoint at ``now``, or ``None`` while holding. ``hold_reason`` says why it
    holds ("stale_commands", "idle" before the first trajectory and after the last point, "fault", ...).
    """

    def __init__(self, joint_names: Sequence[str], lower=None, upper=None, stale_command_s: float = 0.5):
        self.joint_names = tuple(joint_names)
        n = len(self.joint_names)
        self.lower = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        self.upper = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=float)
        if self.lower.shape != (n,) or self.upper.shape != (n,):
            raise ValueError(f"limits must have {n} entries")
        if not (stale_command_s > 0):
            raise ValueError(f"stale_command_s must be > 0, got {stale_command_s}")
        self.stale_command_s = float(stale_command_s)
        self._active: _ActiveTrajectory | None = None
        self.hold_reason: str | None = "idle"
        self.last_receipt: float | None = None  # of the last accepted trajectory

    @property
    def active(self) -> bool:
        return self._active is not None

    def hold(self, reason: str) -> None:
        self._active = None
        self.hold_reason = reason

    def accept(self, joint_names: Sequence[str], points: Sequence[tuple], now: float, start: Sequence[float],
               start_time: float | None = None) -> None:
        """Replace the current trajectory. Raises TrajectoryRejected (the current one continues)."""
        start = np.asarray(start, dtype=float).reshape(-1)
        if start.shape != (len(self.joint_names),) or not np.all(np.isfinite(start)):
            raise ValueError(f"start setpoint must be {len(self.joint_names)} finite values")
        traj = validate(self.joint_names, joint_names, [float(p[1]) for p in points], [list(p[0]) for p in points],
                        now=now, start_time=start_time,
                        velocities=[list(p[2]) if len(p) > 2 else [] for p in points])
        for k, ordered in enumerate(traj.positions):
            bad = np.flatnonzero((ordered < self.lower) | (ordered > self.upper))
            if bad.size:
                j = int(bad[0])
                raise TrajectoryRejected(
                    f"point {k}: {self.joint_names[j]} = {ordered[j]:.4f} rad outside "
                    f"[{self.lower[j]:.4f}, {self.upper[j]:.4f}] (limits minus margin)"
                )
        due = (now if start_time is None else start_time) + traj.times
        self.last_receipt = now
        if due[0] > now:  # from the setpoint at receipt to the first point, then point to point
            self._active = _ActiveTrajectory(np.concatenate([[now], due]), np.vstack([start, traj.positions]))
        else:  # the first point is already due: follow the points on their own times (JTC)
            self._active = _ActiveTrajectory(due, traj.positions)
        self.hold_reason = None

    def sample(self, now: float) -> np.ndarray | None:
        """Setpoint at ``now`` (None while holding); abandons a running trajectory gone stale."""
        active = self._active
        if active is None:
            return None
        if self.last_receipt is not None and now - self.last_receipt > self.stale_command_s:
            self.hold("stale_commands")  # still active = still moving (finished motions go idle)
            return None
        return active.sample(now)

    def finished(self, now: float) -> bool:
        return self._active is None or now >= self._active.t_end
