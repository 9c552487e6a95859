"""A joint-trajectory follower with ros2_control JointTrajectoryController semantics (pure Python).

What the real xArm stack does with ``/xarm6_traj_controller/joint_trajectory`` and
``/xarm_gripper_traj_controller/joint_trajectory``, so ``sim_node`` behaves the same:

* which messages are accepted: :mod:`causeway_core.jtc` (all the controller's joints, at least one
  point, times strictly increasing, ...); a rejected message changes nothing — the motion in
  progress continues to its end (an empty trajectory is rejected: Jazzy discards it);
* point k is due at ``header.stamp + time_from_start[k]``, or counted from the receipt when the
  stamp is 0;
* the setpoint moves linearly from where it was at receipt to the first point (reached when due),
  then between points — a point already due is jumped to; after the last point it stays there
  (holding = a one-point trajectory at the measured joints);
* a newer trajectory replaces the older one at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from causeway_core.jtc import TrajectoryRejected, validate

__all__ = ["TrajectoryFollower", "TrajectoryRejected"]


@dataclass
class _Active:
    t_receipt: float
    start: np.ndarray  # setpoint at receipt
    due: np.ndarray  # (P,) when each point is due [s, absolute], strictly increasing
    points: np.ndarray  # (P, n)


class TrajectoryFollower:
    """Setpoints over time for ``n`` joints given JTC-style trajectory messages."""

    def __init__(self, joint_names: tuple[str, ...], initial: np.ndarray):
        self.joint_names = tuple(joint_names)
        self._hold = np.asarray(initial, dtype=float).reshape(len(self.joint_names)).copy()
        self._active: _Active | None = None

    def reset(self, position) -> None:
        self._hold = np.asarray(position, dtype=float).reshape(len(self.joint_names)).copy()
        self._active = None

    def setpoint(self, t: float) -> np.ndarray:
        a = self._active
        if a is None:
            return self._hold.copy()
        if t >= a.due[-1]:
            return a.points[-1].copy()
        k = int(np.searchsorted(a.due, t, side="right"))  # the next point due
        t_prev, q_prev = (a.t_receipt, a.start) if k == 0 else (a.due[k - 1], a.points[k - 1])
        s = (t - t_prev) / max(a.due[k] - t_prev, 1e-9)
        return q_prev + float(np.clip(s, 0.0, 1.0)) * (a.points[k] - q_prev)

    def command(self, t: float, names, times, points, start_time: float | None = None, velocities=None) -> None:
        """Apply one trajectory message received at time ``t`` (``start_time``: its non-zero
        header.stamp on the same clock, None for 0). Raises TrajectoryRejected (a ValueError) and
        leaves the motion in progress untouched when the controller would discard the message."""
        traj = validate(self.joint_names, names, list(times), points, now=t, start_time=start_time,
                        velocities=velocities)
        start = self.setpoint(t)
        t0 = t if start_time is None else start_time
        self._active = _Active(t_receipt=t, start=start, due=t0 + traj.times, points=traj.positions)
        self._hold = traj.positions[-1].copy()
