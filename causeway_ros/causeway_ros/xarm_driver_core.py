"""The xarm_driver's mechanics without ROS: the SDK session, its configuration and limits, and the
stop rules (DESIGN.md §4: the driver consumes the same JointTrajectory
topics as xarm_ros2's ros2_control controllers, for robots without xarm_ros2).

Pieces, each usable and testable alone:

* :class:`TrajectoryChannel` (:mod:`causeway_ros.xarm_trajectory`) — one controller's
  JointTrajectoryController semantics (acceptance rules, timing, interpolation, stale commands).
* :class:`ArmServoStreamer` (:mod:`causeway_ros.xarm_motion`) — per servo tick, the JTC setpoint
  through a jerk-limited filter (ruckig: safety.yaml's velocity, acceleration and jerk limits),
  inside the joint limits minus the safety margin; a hold while moving brakes to rest under the
  same limits, then nothing is streamed: the arm stays at its last servo target.
* gripper mapping and :class:`GripperCommander` (:mod:`causeway_ros.xarm_gripper`) — drive_joint
  0 rad (open) ↔ 850 pulses, 0.85 rad (closed) ↔ 0 pulses; targets sent only on change.
* :class:`XArmDriverCore` — the SDK session: start-up (connect and read, nothing that moves or
  clears errors), the operator's enable (clean error/warn, motion_enable, set_mode(1),
  set_state(0)), latched faults, checked calls (a non-zero return code or an exception is a fault →
  ``set_state(4)``), controller errors reported by the SDK's error/warn callback, the **measured**
  joint read-back (``get_joint_states(is_radian=True, num=2)``: encoder positions and velocities;
  never ``get_servo_angle()`` without ``is_real``, which returns the controller's *targets*), the
  tracking check (last servo target vs measured beyond ``max_tracking_error_rad`` → fault), and
  shutdown (``set_mode(0)``, ``set_state(4)``, disconnect).

SI units throughout (rad, s); the SDK boundary is radians for joints (``is_radian=True``) and
pulses for the gripper. Times are ``time.monotonic()`` seconds unless a caller passes its own.
"""

from __future__ import annotations

import importlib
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from causeway_core.jtc import TrajectoryRejected  # noqa: F401 - callers catch it from here
from causeway_ros.xarm_gripper import (  # noqa: F401 - re-exported: the driver's names in one place
    DRIVE_JOINT_CLOSED_RAD,
    DRIVE_JOINT_OPEN_RAD,
    GRIPPER_JOINT,
    GripperCommander,
    drive_joint_to_pulse,
    pulse_to_drive_joint,
)
from causeway_ros.xarm_motion import ArmServoStreamer, MotionError, ServoCommand, TrackingMonitor  # noqa: F401
from causeway_ros.xarm_trajectory import ARM_JOINTS, TrajectoryChannel  # noqa: F401

# ---------------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class XArmDriverConfig:
    """The driver's settings (hardware_config/config/xarm_driver.yaml; node parameters override)."""

    robot_ip: str
    api_factory: str = "xarm.wrapper:XArmAPI"
    servo_rate_hz: float = 100.0
    joint_state_rate_hz: float = 50.0
    gripper_rate_hz: float = 10.0
    stale_command_s: float = 0.5
    enable_gripper: bool = True
    gripper_speed_rpm: float = 2000.0
    gripper_deadband_pulse: float = 5.0
    startup_timeout_s: float = 3.0
    max_tracking_error_rad: float = 0.1

    def __post_init__(self) -> None:
        if not isinstance(self.robot_ip, str) or not self.robot_ip:
            raise ValueError("xarm_driver.robot_ip must be a non-empty string (the arm's IP address)")
        if not isinstance(self.api_factory, str) or ":" not in self.api_factory:
            raise ValueError(f"xarm_driver.api_factory must be 'module:Class', got {self.api_factory!r}")
        for name in ("servo_rate_hz", "joint_state_rate_hz", "gripper_rate_hz", "stale_command_s",
                     "gripper_speed_rpm", "startup_timeout_s", "max_tracking_error_rad"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"xarm_driver.{name} must be a finite number > 0, got {v!r}")
        v = self.gripper_deadband_pulse
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError(f"xarm_driver.gripper_deadband_pulse must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class JointLimits:
    """Streamable joint range (rad): URDF limits of robot.yaml shrunk by safety.yaml's margin, and
    safety.yaml's joint velocity, acceleration and jerk limits (the servo targets' ruckig limits)."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity_rad_s: float
    max_acceleration_rad_s2: float = 10.0
    max_jerk_rad_s3: float = 100.0

    def __post_init__(self) -> None:
        if self.lower.shape != (6,) or self.upper.shape != (6,) or np.any(self.lower >= self.upper):
            raise ValueError("joint limits must be 6 pairs with lower < upper (after the margin)")
        for name in ("max_velocity_rad_s", "max_acceleration_rad_s2", "max_jerk_rad_s3"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"joint limit {name} must be > 0, got {v}")

    @classmethod
    def from_config_files(cls, robot_yaml=None, safety_yaml=None) -> "JointLimits":
        from causeway_core.paths import config_file
        from causeway_core.safety import SafetyConfig

        robot_path = robot_yaml or config_file("robot.yaml")
        robot = yaml.safe_load(open(robot_path).read())
        joints = {j["name"]: j for j in robot["arm"]["joints"]}
        missing = [n for n in ARM_JOINTS if n not in joints]
        if missing:
            raise ValueError(f"{robot_path}: arm.joints lacks {missing}")
        safety = SafetyConfig.load(safety_yaml)
        margin = safety.joint_limit_margin_rad
        lower = np.array([float(joints[n]["lower"]) for n in ARM_JOINTS]) + margin
        upper = np.array([float(joints[n]["upper"]) for n in ARM_JOINTS]) - margin
        return cls(lower, upper, float(safety.max_joint_velocity_rad_s), float(safety.max_joint_acceleration_rad_s2),
                   float(safety.max_joint_jerk_rad_s3))


# ---------------------------------------------------------------------------------------- SDK session


class SdkFault(RuntimeError):
    """The arm reported an error (non-zero return code, controller error, or an SDK exception)."""


def load_api_factory(spec: str) -> Callable[..., Any]:
    """``"module:Attr"`` → the callable (production: ``xarm.wrapper:XArmAPI``)."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"api_factory must be 'module:Class', got {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"api_factory {spec!r}: cannot import {module_name}: {exc}") from exc
    try:
        return getattr(module, attr)
    except AttributeError as exc:
        raise ValueError(f"api_factory {spec!r}: {module_name} has no {attr}") from exc


@dataclass
class JointReading:
    arm: np.ndarray  # (6,) rad, measured (encoders)
    drive_joint: float  # rad
    t: float  # when the arm angles were read
    arm_velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))  # (6,) rad/s, measured
    drive_joint_velocity: float = 0.0  # rad/s, from successive gripper readings


# get_joint_states (measured positions and velocities) exists from this controller firmware on; before
# it the SDK can only report targets (get_servo_angle without is_real; is_real needs 1.9.110).
MIN_FIRMWARE = (1, 9, 0)


@dataclass
class FaultRecord:
    cause: str
    detail: str
    t: float


class XArmDriverCore:
    """The arm session: start-up, servo and gripper ticks, joint read-back, faults, shutdown.

    Thread model (what the node does): one thread calls :meth:`servo_tick` at the servo rate and
    :meth:`read_joints` at the joint-state rate; another calls :meth:`gripper_tick`; ROS callbacks
    call :meth:`on_arm_trajectory` / :meth:`on_gripper_trajectory`. One lock guards the state;
    the SDK serialises its own socket.

    Start-up (:meth:`connect`) moves nothing and clears nothing; motion needs :meth:`enable`, the
    operator's step (``causeway arm enable``), which is where clean_error / motion_enable run.

    Fault rule (latched): a non-zero return code from any SDK call, an exception from the SDK, a
    non-zero controller ``error_code`` (the SDK's error/warn callback, or already at start-up), or
    a tracking error (the last servo target and the measured joints apart by more than
    ``max_tracking_error_rad``) stops the arm with ``set_state(4)`` once and stops all commanding
    until the next :meth:`enable`; the measured joints are still read. Controller warnings alone
    are logged, not stopped on.
    """

    def __init__(self, config: XArmDriverConfig, limits: JointLimits, api_factory: Callable[..., Any] | None = None,
                 log: Callable[[str, str], None] | None = None, clock: Callable[[], float] | None = None):
        self.config = config
        self.limits = limits
        self._factory = api_factory or load_api_factory(config.api_factory)
        self._log = log or (lambda level, msg: None)
        self.clock = clock or time.monotonic
        self._lock = threading.RLock()
        self.api: Any = None
        self.arm: ArmServoStreamer | None = None
        self.gripper = GripperCommander(config.stale_command_s, config.gripper_deadband_pulse)
        self.fault: FaultRecord | None = None
        self._pending_controller_error: tuple[int, int] | None = None
        self._pending_lock = threading.Lock()  # the SDK calls back from its report thread
        self.rejected_trajectories = 0
        self.stale_holds = 0
        self._reported: set[str] = set()
        self.reading: JointReading | None = None
        self.gripper_pulse: float | None = None
        self.servo_commands = 0
        self.limited_steps = 0
        self.braking_steps = 0
        self.tracking = TrackingMonitor(config.max_tracking_error_rad)
        self.enabled = False  # motion enabled by an operator (enable()); a fault or disable() clears it
        self._last_target: np.ndarray | None = None  # the last servo target the arm accepted
        self._closed = False

    # ------------------------------------------------------------------ logging

    def _once(self, key: str, level: str, msg: str) -> None:
        if key not in self._reported:
            self._reported.add(key)
            self._log(level, msg)

    # ------------------------------------------------------------------ checked SDK calls

    def _call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        """Call ``api.<name>``; a non-zero code (int, or first item of a tuple) or an exception → SdkFault."""
        try:
            ret = getattr(self.api, name)(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - any SDK failure is a fault
            raise SdkFault(f"{name} raised {type(exc).__name__}: {exc}") from exc
        code = ret[0] if isinstance(ret, (tuple, list)) else ret
        if isinstance(code, bool) or not isinstance(code, int):
            return ret
        if code != 0:
            err = getattr(self.api, "error_code", 0)
            suffix = f" (controller error_code {err})" if isinstance(err, int) and err else ""
            raise SdkFault(f"{name} returned code {code}{suffix}")
        return ret

    def connect(self) -> None:
        """Connect and read the arm — nothing that moves it or clears its errors: the driver's
        start-up (lifecycle configure). An error the controller already reports is a fault here,
        until an operator's :meth:`enable`."""
        cfg = self.config
        try:
            self.api = self._factory(cfg.robot_ip, is_radian=True)
        except Exception as exc:  # noqa: BLE001 - XArmAPI raises a bare Exception when it cannot connect
            raise SdkFault(f"could not connect to the xArm at {cfg.robot_ip}: {exc}") from exc
        if not getattr(self.api, "connected", False):
            raise SdkFault(f"could not connect to the xArm at {cfg.robot_ip}")
        version = getattr(self.api, "version_number", None)
        if isinstance(version, (tuple, list)) and len(version) >= 3 and all(isinstance(v, int) for v in version[:3]) \
                and tuple(version[:3]) < MIN_FIRMWARE:
            raise SdkFault(f"controller firmware {'.'.join(map(str, version[:3]))} cannot report measured joints "
                           f"(get_joint_states needs >= {'.'.join(map(str, MIN_FIRMWARE))}); update the firmware")
        self.api.register_error_warn_changed_callback(self._on_error_warn)
        q0, v0 = self._read_arm()
        if cfg.enable_gripper:
            _, pulse = self._call("get_gripper_position")
            self.gripper_pulse = float(pulse)
        self.reading = JointReading(q0, self._drive_joint(), self.clock(), v0)
        _, (err, warn) = self._call("get_err_warn_code")
        if err:
            with self._lock:
                self.fault = FaultRecord("controller_error", f"controller error_code {err} (warn_code {warn}) "
                                         "at start-up", self.clock())
            self._log("error", f"the xArm reports error_code {err}: clear its cause, then enable")
        self._log("info", f"connected to the xArm at {cfg.robot_ip}; joints {np.round(q0, 4).tolist()}; "
                  "motion disabled until enabled (causeway arm enable)")

    def enable(self) -> None:
        """The operator step: clean_error, clean_warn, motion_enable(True), set_mode(1), set_state(0),
        the gripper's mode/enable/speed; streaming restarts from the measured joints and the fault
        is cleared. Raises SdkFault (the arm stays disabled, the fault stays or is the new one)."""
        cfg = self.config
        with self._lock:
            self.enabled = False
        try:
            self._call("clean_error")
            self._call("clean_warn")
            self._call("motion_enable", enable=True)
            self._call("set_mode", 1)
            self._call("set_state", 0)
            deadline = self.clock() + cfg.startup_timeout_s
            while True:
                _, state = self._call("get_state")
                if state in (1, 2):  # 1 moving, 2 ready; 3 paused, 4 stopped
                    break
                if self.clock() > deadline:
                    _, (err, warn) = self._call("get_err_warn_code")
                    raise SdkFault(f"xArm did not become ready within {cfg.startup_timeout_s} s "
                                   f"(state {state}, error_code {err}, warn_code {warn})")
                time.sleep(0.02)
            q0, v0 = self._read_arm()
            if cfg.enable_gripper:
                self._call("set_gripper_mode", 0)
                self._call("set_gripper_enable", True)
                self._call("set_gripper_speed", int(round(cfg.gripper_speed_rpm)))
                _, pulse = self._call("get_gripper_position")
                self.gripper_pulse = float(pulse)
        except SdkFault as exc:
            with self._lock:
                self.fault = FaultRecord("enable_failed", str(exc), self.clock())
            try:
                self.api.set_state(4)
            except Exception:  # noqa: BLE001 - it failed already; the arm is not enabled
                pass
            self._log("error", f"enable failed, motion stays disabled: {exc}")
            raise
        with self._lock:
            with self._pending_lock:
                self._pending_controller_error = None  # what clean_error cleared
            self.arm = ArmServoStreamer(self.limits, cfg.servo_rate_hz, cfg.stale_command_s, q0)
            self._last_target = q0.copy()  # streaming starts from where the arm is measured
            self.gripper = GripperCommander(cfg.stale_command_s, cfg.gripper_deadband_pulse)
            self.gripper.setpoint = np.array([self._drive_joint()])
            self.reading = JointReading(q0, self._drive_joint(), self.clock(), v0)
            self.tracking = TrackingMonitor(cfg.max_tracking_error_rad)
            self._reported.clear()
            self.fault = None
            self.enabled = True
        self._log("info", f"xArm enabled: servo mode (mode 1, state 0); joints {np.round(q0, 4).tolist()}")

    def disable(self, reason: str) -> None:
        """Stop commanding (an operator's deactivate): no more targets, ``set_state(4)``."""
        with self._lock:
            if not self.enabled:
                return
            self.enabled = False
            if self.arm is not None:
                self.arm.channel.hold(reason)
            self.gripper.channel.hold(reason)
        try:
            self._call("set_state", 4)
        except SdkFault as exc:
            self._log("error", f"disable: {exc}")
        self._log("info", f"motion disabled ({reason}): set_state(4)")

    def start(self) -> None:
        """:meth:`connect` then :meth:`enable` (what the node does on start + ``causeway arm enable``)."""
        self.connect()
        self.enable()

    # ------------------------------------------------------------------ faults

    def _on_error_warn(self, data: Mapping[str, Any]) -> None:
        """SDK error/warn-changed callback (SDK report thread): only records; the servo tick acts."""
        try:
            err, warn = int(data.get("error_code", 0)), int(data.get("warn_code", 0))
        except (TypeError, ValueError, AttributeError):
            err, warn = -1, 0
        with self._pending_lock:
            if self._pending_controller_error is None or err:  # never let a later warning hide an error
                self._pending_controller_error = (err, warn)

    def _check_controller_report(self) -> None:
        with self._pending_lock:
            pending, self._pending_controller_error = self._pending_controller_error, None
        if pending is None:
            return
        err, warn = pending
        if err:
            self.stop_for_fault("controller_error", f"controller error_code {err} (warn_code {warn})")
        elif warn:
            self._once(f"warn{warn}", "warn", f"controller warn_code {warn} (not stopping)")

    def stop_for_fault(self, cause: str, detail: str) -> None:
        """Stop the arm (set_state(4)) once; no more targets are streamed until :meth:`enable`."""
        with self._lock:
            if self.fault is not None:
                return
            self.fault = FaultRecord(cause, detail, self.clock())
            self.enabled = False
            if self.arm is not None:
                self.arm.channel.hold("fault")
            self.gripper.channel.hold("fault")
            self._log("error", f"stopping the arm ({cause}): {detail}; set_state(4)")
            try:
                code = self.api.set_state(4)
                if code != 0:
                    self._log("error", f"set_state(4) returned {code}")
            except Exception as exc:  # noqa: BLE001 - nothing more can be done from here
                self._log("error", f"set_state(4) raised {type(exc).__name__}: {exc}")

    def _guarded(self, what: Callable[[], Any]) -> Any:
        try:
            return what()
        except SdkFault as exc:
            self.stop_for_fault("sdk_error", str(exc))
            return None

    # ------------------------------------------------------------------ commands in

    def on_arm_trajectory(self, joint_names, points, now: float | None = None, start_time: float | None = None) -> str:
        """Accept an arm JointTrajectory; returns "accepted" or "rejected: …" (logged once per cause;
        the motion in progress continues)."""
        now = self.clock() if now is None else now
        with self._lock:
            if self.fault is not None or not self.enabled:
                return "ignored: " + ("faulted" if self.fault else "motion not enabled")
            try:
                self.arm.on_trajectory(joint_names, points, now, start_time)
            except TrajectoryRejected as exc:
                self.rejected_trajectories += 1
                self._once(f"arm_reject:{str(exc)[:24]}", "warn",
                           f"arm trajectory rejected (the motion in progress continues): {exc}")
                return f"rejected: {exc}"
            return "accepted"

    def on_gripper_trajectory(self, joint_names, points, now: float | None = None,
                              start_time: float | None = None) -> str:
        now = self.clock() if now is None else now
        with self._lock:
            if self.fault is not None or not self.enabled or not self.config.enable_gripper:
                return "ignored: " + ("faulted" if self.fault else "gripper disabled" if self.enabled
                                      else "motion not enabled")
            measured = pulse_to_drive_joint(self.gripper_pulse) if self.gripper_pulse is not None else None
            try:
                self.gripper.on_trajectory(joint_names, points, now, measured, start_time)
            except TrajectoryRejected as exc:
                self.rejected_trajectories += 1
                self._once("gripper_reject", "warn", f"gripper trajectory rejected (the motion in progress continues): {exc}")
                return f"rejected: {exc}"
            return "accepted"

    # ------------------------------------------------------------------ ticks

    def servo_tick(self, now: float | None = None) -> np.ndarray | None:
        """One servo cycle: the target streamed with set_servo_angle_j(…, is_radian=True), or None."""
        now = self.clock() if now is None else now
        self._check_controller_report()
        with self._lock:
            if self.fault is not None or not self.enabled or self.arm is None:
                return None
            reason_before = self.arm.channel.hold_reason
            try:
                command = self.arm.tick(now)
            except MotionError as exc:
                self.stop_for_fault("internal_error", str(exc))
                return None
            reason = self.arm.channel.hold_reason
            if reason == "stale_commands" and reason_before != reason:
                self.stale_holds += 1
                self._log("warn", f"no arm trajectory for {self.config.stale_command_s} s while moving: holding "
                          "(braking to rest)")
            if command is None:
                return None
            if command.braking:
                self.braking_steps += 1
            elif command.limited:
                self.limited_steps += 1
                m = self.arm.motion
                self._once("motion_limit", "warn",
                           f"servo targets limited to {m.velocity_rad_s} rad/s, {m.acceleration_rad_s2} rad/s^2, "
                           f"{m.jerk_rad_s3} rad/s^3 (the trajectory asks for more)")
            ok = self._guarded(lambda: self._call("set_servo_angle_j", command.target.tolist(), is_radian=True))
            if ok is None:
                return None
            self.servo_commands += 1
            self._last_target = command.target.copy()
            return command.target

    def gripper_tick(self, now: float | None = None) -> float | None:
        """One gripper cycle: read the position, send a changed target (pulses) if any."""
        if not self.config.enable_gripper:
            return None
        now = self.clock() if now is None else now
        self._check_controller_report()
        if self.fault is not None or not self.enabled:
            self._read_gripper_quietly()
            return None
        got = self._guarded(lambda: self._call("get_gripper_position"))
        if got is None:
            return None
        with self._lock:
            self.gripper_pulse = float(got[1])
            if self.fault is not None:
                return None
            pulse = self.gripper.tick(now, self.gripper_pulse)
        if pulse is None:
            return None
        sent = self._guarded(lambda: self._call(
            "set_gripper_position", pulse, wait=False, speed=int(round(self.config.gripper_speed_rpm)),
            wait_motion=False))
        return None if sent is None else pulse

    def _read_gripper_quietly(self) -> None:
        try:
            code, pulse = self.api.get_gripper_position()
            if code == 0 and pulse is not None:
                self.gripper_pulse = float(pulse)
        except Exception:  # noqa: BLE001 - already faulted; keep reporting what can be read
            pass

    def _parse_joint_states(self, ret) -> tuple[np.ndarray, np.ndarray]:
        _, states = ret
        try:
            q = np.asarray(states[0][:6], dtype=float)
            v = np.asarray(states[1][:6], dtype=float)
        except (TypeError, IndexError, ValueError) as exc:
            raise SdkFault(f"get_joint_states returned {states!r}") from exc
        if q.shape != (6,) or v.shape != (6,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise SdkFault(f"get_joint_states returned {states!r}")
        return q, v

    def _read_arm(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured joint positions (rad) and velocities (rad/s): the encoders, not the targets."""
        return self._parse_joint_states(self._call("get_joint_states", is_radian=True, num=2))

    def _drive_joint(self) -> float:
        return pulse_to_drive_joint(self.gripper_pulse) if self.gripper_pulse is not None else DRIVE_JOINT_OPEN_RAD

    def read_joints(self, now: float | None = None) -> JointReading | None:
        """Measured arm joints and velocities + the last gripper reading; checks tracking (last servo
        target vs measured); after a fault, reads quietly (the joint states go on)."""
        now = self.clock() if now is None else now
        if self.fault is None:
            got = self._guarded(self._read_arm)
            if got is None:
                return None
        else:
            try:
                ret = self.api.get_joint_states(is_radian=True, num=2)
                if ret[0] != 0:
                    return None
                got = self._parse_joint_states(ret)
            except Exception:  # noqa: BLE001 - faulted already
                return None
        q, v = got
        drive = self._drive_joint()
        previous = self.reading
        dv = 0.0
        if previous is not None and now > previous.t:
            dv = (drive - previous.drive_joint) / (now - previous.t)
        self.reading = JointReading(q, drive, now, v, dv)
        with self._lock:
            target = self._last_target
        if self.fault is None and self.enabled and target is not None:
            problem = self.tracking.check(target, q)
            if problem is not None:
                self.stop_for_fault("tracking_error", problem)
        return self.reading

    # ------------------------------------------------------------------ shutdown

    def shutdown(self) -> None:
        """set_mode(0), set_state(4), disconnect — each attempted even if an earlier one fails."""
        with self._lock:
            if self._closed or self.api is None:
                return
            self._closed = True
            if self.arm is not None:
                self.arm.channel.hold("shutdown")
            for name, args in (("set_mode", (0,)), ("set_state", (4,))):
                try:
                    code = getattr(self.api, name)(*args)
                    if code != 0:
                        self._log("error", f"shutdown: {name}{args} returned {code}")
                except Exception as exc:  # noqa: BLE001
                    self._log("error", f"shutdown: {name}{args} raised {type(exc).__name__}: {exc}")
            try:
                self.api.release_error_warn_changed_callback(self._on_error_warn)
            except Exception:  # noqa: BLE001
                pass
            try:
                self.api.disconnect()
            except Exception as exc:  # noqa: BLE001
                self._log("error", f"shutdown: disconnect raised {type(exc).__name__}: {exc}")
            self._log("info", "xArm released: mode 0, state 4, disconnected")
