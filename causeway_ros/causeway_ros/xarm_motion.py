"""What the xArm receives each servo tick: the JointTrajectoryController setpoint, made followable by
a jerk-limited online trajectory generator (ruckig), and the check that the arm follows it.

* :class:`MotionLimits` — per-joint velocity, acceleration and jerk limits (safety.yaml:
  ``max_joint_velocity_rad_s``, ``max_joint_acceleration_rad_s2``, ``max_joint_jerk_rad_s3``).
* :class:`JerkLimiter` — one ruckig instance over the 6 joints at the servo period: each tick moves
  the streamed state (position, velocity, acceleration) toward the setpoint and its velocity within
  the limits, all joints time-synchronised (ruckig's default), or brakes to rest. The setpoint is
  chased to arrive at rest, so a moving setpoint is followed with a lag of about its braking
  distance (v²/2a: 5 mm-rad at 0.3 rad/s) and the motion never runs back. Ruckig (the
  community version) has no position limits, so the streamer clamps positions to the joint range.
* :class:`ArmServoStreamer` — per servo tick, the target sent with ``set_servo_angle_j`` (rad):
  the JTC channel's setpoint through the limiter, kept inside the joint limits minus the safety
  margin (a setpoint that starts outside the range is never pushed further out, and comes back in
  under the limits). When the channel holds while the arm moves (stale commands, a one-point hold
  that is already reached by time) the streamer brakes to rest under the same limits, then stops
  streaming: the arm stays at its last target. A fault streams nothing (the controller stops the arm).
* :class:`TrackingMonitor` — the last streamed target against the measured joints: an error beyond
  ``max_tracking_error_rad`` on any joint is a tracking fault (the arm is blocked, lost its servo
  or lags far behind the commands).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig

from causeway_core.jtc import TrajectoryRejected  # noqa: F401 - re-exported for callers of the streamer
from causeway_ros.xarm_trajectory import ARM_JOINTS, TrajectoryChannel

REACHED_TOLERANCE_RAD = 1e-9
AT_REST = 1e-9  # |velocity| (rad/s) and |acceleration| (rad/s^2) below which the streamed state is at rest


class MotionError(RuntimeError):
    """The online trajectory generator refused its input (a bug or a non-finite setpoint)."""


@dataclass(frozen=True)
class MotionLimits:
    velocity_rad_s: float
    acceleration_rad_s2: float
    jerk_rad_s3: float

    def __post_init__(self) -> None:
        for name in ("velocity_rad_s", "acceleration_rad_s2", "jerk_rad_s3"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"motion limit {name} must be a finite number > 0, got {v!r}")


class JerkLimiter:
    """Ruckig over ``n`` joints at period ``dt``: the streamed state moves toward a target under the limits."""

    def __init__(self, n: int, dt: float, limits: MotionLimits, q0) -> None:
        self.n, self.dt, self.limits = n, float(dt), limits
        self._otg = Ruckig(n, self.dt)
        self._inp = InputParameter(n)
        self._out = OutputParameter(n)
        self._inp.max_velocity = [limits.velocity_rad_s] * n
        self._inp.max_acceleration = [limits.acceleration_rad_s2] * n
        self._inp.max_jerk = [limits.jerk_rad_s3] * n
        self.reset(q0)

    def reset(self, q) -> None:
        """At rest at ``q``."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"limiter state must be {self.n} finite positions, got {q}")
        self.position, self.velocity, self.acceleration = q.copy(), np.zeros(self.n), np.zeros(self.n)

    @property
    def at_rest(self) -> bool:
        return bool(np.all(np.abs(self.velocity) <= AT_REST) and np.all(np.abs(self.acceleration) <= AT_REST))

    def _step(self) -> np.ndarray:
        inp = self._inp
        inp.current_position = self.position.tolist()
        inp.current_velocity = self.velocity.tolist()
        inp.current_acceleration = self.acceleration.tolist()
        result = self._otg.update(inp, self._out)
        if result not in (Result.Working, Result.Finished):
            raise MotionError(f"ruckig refused the step ({result}): state {self.position.tolist()}, "
                              f"target {list(inp.target_position)}")
        self.position = np.array(self._out.new_position, dtype=float)
        self.velocity = np.array(self._out.new_velocity, dtype=float)
        self.acceleration = np.array(self._out.new_acceleration, dtype=float)
        if result == Result.Finished and inp.control_interface == ControlInterface.Velocity:
            self.velocity[:] = 0.0
            self.acceleration[:] = 0.0
        return self.position.copy()

    def follow(self, target, target_velocity=None) -> np.ndarray:
        """One tick toward ``target`` (arriving with ``target_velocity``, clipped to the limit; 0 by default)."""
        target = np.asarray(target, dtype=float).reshape(-1)
        if target.shape != (self.n,) or not np.all(np.isfinite(target)):
            raise MotionError(f"setpoint must be {self.n} finite values, got {target}")
        v = np.zeros(self.n) if target_velocity is None else np.asarray(target_velocity, dtype=float).reshape(-1)
        vmax = self.limits.velocity_rad_s
        self._inp.control_interface = ControlInterface.Position
        self._inp.target_position = target.tolist()
        self._inp.target_velocity = np.clip(v, -vmax, vmax).tolist()
        self._inp.target_acceleration = [0.0] * self.n
        return self._step()

    def brake(self) -> np.ndarray:
        """One tick toward rest (velocity control to zero), under the acceleration and jerk limits."""
        self._inp.control_interface = ControlInterface.Velocity
        self._inp.target_velocity = [0.0] * self.n
        self._inp.target_acceleration = [0.0] * self.n
        return self._step()


@dataclass(frozen=True)
class ServoCommand:
    target: np.ndarray  # (6,) rad, what set_servo_angle_j receives
    limited: bool  # the limiter kept this target off the JTC setpoint (or brakes)
    braking: bool = False  # the channel holds and the arm is being brought to rest


class ArmServoStreamer:
    """JTC setpoint → jerk-limited servo target, inside the joint limits (DESIGN §4 ``xarm_driver``)."""

    def __init__(self, limits, servo_rate_hz: float, stale_command_s: float, q_initial,
                 motion: MotionLimits | None = None):
        self.limits = limits
        self.dt = 1.0 / float(servo_rate_hz)
        self.motion = motion or MotionLimits(limits.max_velocity_rad_s, limits.max_acceleration_rad_s2,
                                             limits.max_jerk_rad_s3)
        self.max_step_per_tick_rad = self.motion.velocity_rad_s * self.dt
        self.channel = TrajectoryChannel(ARM_JOINTS, limits.lower, limits.upper, stale_command_s)
        q0 = np.asarray(q_initial, dtype=float).reshape(-1)
        if q0.shape != (6,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"initial joint positions must be 6 finite values, got {q0}")
        self.limiter = JerkLimiter(6, self.dt, self.motion, q0)

    @property
    def setpoint(self) -> np.ndarray:
        """The last target streamed (or the measured start)."""
        return self.limiter.position.copy()

    def on_trajectory(self, joint_names, points, now: float, start_time: float | None = None) -> None:
        """Hand a received arm trajectory to the JTC channel (raises TrajectoryRejected: nothing changes)."""
        self.channel.accept(joint_names, points, now, start=self.limiter.position, start_time=start_time)

    def _clamp(self, previous: np.ndarray, target: np.ndarray) -> np.ndarray:
        # Inside the range; a joint already outside (started in the margin band) is never pushed
        # further out, and the limiter brings it in.
        lo = np.minimum(self.limits.lower, previous)
        hi = np.maximum(self.limits.upper, previous)
        clamped = np.clip(target, lo, hi)
        hit = clamped != target
        if np.any(hit):  # stopped by the limit: that joint is at rest there
            self.limiter.position = clamped.copy()
            self.limiter.velocity[hit] = 0.0
            self.limiter.acceleration[hit] = 0.0
        return clamped

    def tick(self, now: float) -> ServoCommand | None:
        """The next servo target, or None: nothing to stream (the arm stays at its last target)."""
        previous = self.limiter.position.copy()
        desired = self.channel.sample(now)
        if desired is None:
            if self.limiter.at_rest:
                return None
            return ServoCommand(self._clamp(previous, self.limiter.brake()), limited=True, braking=True)
        if (float(np.max(np.abs(desired - previous))) <= REACHED_TOLERANCE_RAD and self.limiter.at_rest
                and self.channel.finished(now)):
            self.channel.hold("idle")  # reached the end: nothing new to stream
            return None
        # Chase the setpoint itself, to arrive at rest: the streamed motion lags a moving setpoint by
        # about its braking distance but never runs back (a target velocity would make ruckig back
        # off to build up speed when the setpoint is only a tick ahead).
        target = self._clamp(previous, self.limiter.follow(desired))
        limited = float(np.max(np.abs(target - desired))) > 1e-6
        return ServoCommand(target.copy(), limited)


class TrackingMonitor:
    """Command vs measurement: the largest joint error between the last streamed target and the
    measured joints, and whether it exceeds ``max_error_rad``."""

    def __init__(self, max_error_rad: float) -> None:
        if not (math.isfinite(max_error_rad) and max_error_rad > 0):
            raise ValueError(f"max tracking error must be > 0, got {max_error_rad}")
        self.max_error_rad = float(max_error_rad)
        self.largest_rad = 0.0

    def check(self, commanded, measured) -> str | None:
        """None when within the threshold, else what is wrong (joint, error, threshold)."""
        err = np.abs(np.asarray(commanded, dtype=float) - np.asarray(measured, dtype=float))
        j = int(np.argmax(err))
        self.largest_rad = max(self.largest_rad, float(err[j]))
        if float(err[j]) > self.max_error_rad:
            return (f"joint{j + 1} tracking error {float(err[j]):.4f} rad > {self.max_error_rad} rad "
                    f"(commanded {float(np.asarray(commanded)[j]):.4f}, measured {float(np.asarray(measured)[j]):.4f})")
        return None
