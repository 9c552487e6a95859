"""The topic-interface rules of ros2_control's JointTrajectoryController (Jazzy), pure Python.

What ``<controller>/joint_trajectory`` accepts on the real xArm stack (xarm_ros2 + ros2_control),
so the sim follower (``sim_bridge.trajectory``) and the own driver (``causeway_ros.xarm_driver_core``)
accept and reject exactly the same messages. A rejected message changes nothing: the
motion in progress continues to its end, as JTC does. Rules, in JTC's order:

* all of the controller's joints, no more, no fewer (``allow_partial_joints_goal`` defaults to
  false), each a controller joint, none twice;
* a non-zero ``header.stamp`` is the start time; a trajectory that ends before now is rejected; a
  zero stamp means "start at receipt";
* at least one point ("Empty trajectory received." — Jazzy discards empty trajectories; holding is
  a one-point trajectory at the measured joints);
* ``time_from_start`` strictly increasing (the first point may be at 0: the setpoint jumps there);
* per point, one position per joint name; velocities empty or one per joint; the last point's
  velocities zero (``allow_nonzero_velocity_at_trajectory_end`` defaults to false in Jazzy).

Added here (JTC leaves them to the hardware): positions and times must be finite and times >= 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


class TrajectoryRejected(ValueError):
    """A JointTrajectory the controller discards (the motion in progress continues)."""


@dataclass(frozen=True)
class ValidTrajectory:
    """An accepted trajectory in the controller's joint order."""

    start_time: float | None  # header.stamp [s] on the caller's clock; None = start at receipt
    times: np.ndarray  # (P,) time_from_start [s], strictly increasing, >= 0
    positions: np.ndarray  # (P, n)


def validate(controller_joints: Sequence[str], joint_names: Sequence[str], times: Sequence[float],
             positions: Sequence[Sequence[float]], now: float, start_time: float | None = None,
             velocities: Sequence[Sequence[float]] | None = None) -> ValidTrajectory:
    """Apply the rules above; raises :class:`TrajectoryRejected` with JTC's reason."""
    joints, names = tuple(controller_joints), [str(n) for n in joint_names]
    if len(names) != len(joints):
        raise TrajectoryRejected(f"Joints on incoming trajectory {names} don't match the controller joints "
                                 f"{list(joints)} (partial goals are not allowed)")
    if not names:
        raise TrajectoryRejected("Empty joint names on incoming trajectory.")
    if start_time is not None and len(times) and start_time + float(times[-1]) < now:
        raise TrajectoryRejected(f"trajectory with start time {start_time:.3f} s ends in the past "
                                 f"({start_time + float(times[-1]):.3f} s < {now:.3f} s)")
    for name in names:
        if name not in joints:
            raise TrajectoryRejected(f"Incoming joint {name} doesn't match the controller's joints {list(joints)}.")
    if len(set(names)) != len(names):
        raise TrajectoryRejected(f"duplicate joint names {names}")
    if len(positions) == 0:
        raise TrajectoryRejected("Empty trajectory received.")
    if len(times) != len(positions):
        raise TrajectoryRejected(f"{len(times)} times for {len(positions)} points")
    for k, t in enumerate(times):
        if not (math.isfinite(t) and t >= 0):
            raise TrajectoryRejected(f"point {k}: time_from_start {t} must be finite and >= 0")
        if k > 0 and t <= times[k - 1]:
            raise TrajectoryRejected(f"Time between points {k - 1} and {k} is not strictly increasing "
                                     f"({times[k - 1]} s, {t} s)")
    for k, pos in enumerate(positions):
        if len(pos) != len(names):
            raise TrajectoryRejected(f"Mismatch between joint_names ({len(names)}) and positions ({len(pos)}) "
                                     f"at point #{k}.")
        if not all(math.isfinite(float(x)) for x in pos):
            raise TrajectoryRejected(f"point {k} has non-finite positions {list(pos)}")
    if velocities is not None:
        for k, vel in enumerate(velocities):
            if len(vel) not in (0, len(names)):
                raise TrajectoryRejected(f"Mismatch between joint_names ({len(names)}) and velocities ({len(vel)}) "
                                         f"at point #{k}.")
        if len(velocities) == len(positions) and any(float(v) != 0.0 for v in velocities[-1]):
            raise TrajectoryRejected("Velocity of last trajectory point is not zero "
                                     "(allow_nonzero_velocity_at_trajectory_end is false).")
    order = [names.index(j) for j in joints]
    pts = np.asarray(positions, dtype=float)[:, order]
    return ValidTrajectory(start_time, np.asarray(times, dtype=float), pts)
