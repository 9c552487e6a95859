"""A joint-trajectory follower with ros2_control JointTrajectoryController semantics (pure Python).

What the real xArm stack does with ``/xarm6_traj_controller/joint_trajectory`` and
``/xarm_gripper_traj_controller/joint_trajectory``, so ``sim_node`` behaves the same:

* a trajectory's ``time_from_start`` is measured from its receipt;
* the setpoint moves linearly from where the previous command left it to the first point, then
  between points; after the last point it holds there;
* a newer trajectory replaces the older one at once;
* an empty trajectory (no points) stops: the setpoint holds the *measured* position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class _Active:
    t0: float
    start: np.ndarray
    times: np.ndarray  # (P,) seconds from t0, strictly increasing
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
        dt = t - a.t0
        if dt >= a.times[-1]:
            return a.points[-1].copy()
        k = int(np.searchsorted(a.times, dt, side="right"))
        t_prev = 0.0 if k == 0 else a.times[k - 1]
        q_prev = a.start if k == 0 else a.points[k - 1]
        s = (dt - t_prev) / max(a.times[k] - t_prev, 1e-9)
        return q_prev + max(0.0, s) * (a.points[k] - q_prev)

    def command(self, t: float, names, times, points, measured) -> None:
        """Apply one trajectory message received at time ``t``; raises ValueError if malformed."""
        names = tuple(names)
        if set(names) != set(self.joint_names) or len(names) != len(self.joint_names):
            raise ValueError(f"trajectory joints {names} != {self.joint_names}")
        order = [names.index(j) for j in self.joint_names]
        if len(points) == 0:
            self.reset(measured)  # stop and hold
            return
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != len(names) or not np.all(np.isfinite(pts)):
            raise ValueError("trajectory points must be finite and match joint_names")
        tms = np.asarray(times, dtype=float)
        if tms.shape != (len(pts),) or np.any(tms <= 0) or np.any(np.diff(tms) <= 0):
            raise ValueError("time_from_start must be positive and strictly increasing")
        start = self.setpoint(t)
        self._active = _Active(t0=t, start=start, times=tms, points=pts[:, order])
        self._hold = pts[-1, order].copy()
