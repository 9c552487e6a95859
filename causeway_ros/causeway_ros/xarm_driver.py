"""``ros2 run causeway_ros xarm_driver``: the xArm 6 + xArm Gripper over xarm-python-sdk, for robots
without xarm_ros2 (DESIGN.md §4).

It consumes the topics xarm_ros2's ros2_control controllers would —
``/xarm6_traj_controller/joint_trajectory`` (joint1…joint6, rad) and
``/xarm_gripper_traj_controller/joint_trajectory`` (drive_joint, 0 open … 0.85 closed) — with
JointTrajectoryController semantics, streams the arm in servo mode (mode 1,
``set_servo_angle_j(…, is_radian=True)``) at ``servo_rate_hz`` with interpolation, drives the
gripper (``set_gripper_position`` in pulses: drive_joint 0 rad → 850 open, 0.85 rad → 0 closed)
at ``gripper_rate_hz`` and only on change, and publishes ``/joint_states`` (reliable, as
joint_state_broadcaster) at ``joint_state_rate_hz``: the **measured** joints and velocities
(``get_joint_states(is_radian=True, num=2)``, the encoders; firmware ≥ 1.9.0, else the driver
refuses to start) and ``get_gripper_position``.

Trajectories follow JointTrajectoryController's rules (:mod:`causeway_core.jtc`): an empty, partial
or otherwise invalid trajectory is rejected and the motion in progress continues; holding is a
one-point trajectory at the measured joints. No trajectory for ``stale_command_ms`` while moving →
hold (brake to rest under the limits, then stop streaming; the arm stays at its last servo target).
Targets never leave the joint limits (robot.yaml minus safety.yaml's margin) and follow
safety.yaml's joint velocity, acceleration and jerk limits (ruckig, :mod:`causeway_ros.xarm_motion`).

A lifecycle node; faults latch. Start-up configures it (connect, read the measured joints, publish
/joint_states and /diagnostics) and moves nothing: no ``clean_error``, no ``motion_enable``, no
servo mode. Motion needs an operator's activation — ``causeway arm enable``, or the lifecycle
service ``/xarm_driver/change_state`` (activate) — which cleans the controller's error/warning,
enables motion and enters servo mode (mode 1, state 0). A non-zero SDK return code, an SDK
exception, a controller error (also one already present at start-up) or a tracking error (last
servo target vs measured beyond ``max_tracking_error_rad``) → ``set_state(4)`` at once, and the node
deactivates itself: trajectories are ignored, ``/joint_states`` goes on, ``/diagnostics``
(diagnostic_msgs/DiagnosticArray, status ``xarm_driver: arm``) says ERROR with the cause, and the
policy node holds on it, until the next activation. Inactive without a fault the status is WARN
("motion disabled"); active, OK. SIGINT/SIGTERM: streaming stops, then ``set_mode(0)``,
``set_state(4)``, disconnect.

The mechanics live in :mod:`causeway_ros.xarm_driver_core` (no ROS); this node is the shell:
parameters, topics and the two timing threads (servo + joint states; gripper). Parameter defaults
come from hardware_config/config/xarm_driver.yaml; ``--params-file``/``-p`` override them.
``api_factory`` makes the SDK class injectable (tests pass the recording double
``causeway_ros.xarm_api_double:RecordingXArmAPI``); production runs ``xarm.wrapper:XArmAPI``.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from typing import Any

import rclpy
import yaml
from rclpy.exceptions import ParameterException
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from causeway_ros.parameters import read_only_descriptor
from causeway_ros.xarm_driver_core import (
    ARM_JOINTS,
    GRIPPER_JOINT,
    JointLimits,
    SdkFault,
    XArmDriverConfig,
    XArmDriverCore,
)

NODE_NAME = "xarm_driver"
DIAGNOSTIC_NAME = "xarm_driver: arm"  # the DiagnosticStatus.name policy_node holds on
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ARM_TOPIC = "/xarm6_traj_controller/joint_trajectory"
GRIPPER_TOPIC = "/xarm_gripper_traj_controller/joint_trajectory"
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# As ros2_control's joint_state_broadcaster (system default QoS): a default subscriber receives it,
# and a best-effort one (the policy node's) does too.
JOINT_STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

PARAMETER_DESCRIPTIONS: dict[str, str] = {
    "robot_ip": "IP address of the xArm control box",
    "api_factory": "'module:Class' of the SDK API (production xarm.wrapper:XArmAPI; tests inject a double)",
    "servo_rate_hz": "rate of set_servo_angle_j targets while a trajectory runs (Hz)",
    "joint_state_rate_hz": "rate of /joint_states from get_servo_angle (Hz)",
    "gripper_rate_hz": "rate of gripper reads and (changed) set_gripper_position targets (Hz)",
    "stale_command_ms": "hold when no trajectory arrived for this long while moving (ms)",
    "enable_gripper": "drive the xArm Gripper (false: arm only; drive_joint reported open)",
    "gripper_speed_rpm": "xArm Gripper speed passed to set_gripper_speed / set_gripper_position (r/min)",
    "gripper_deadband_pulse": "send a new gripper target only when it moved by at least this (pulses)",
    "startup_timeout_s": "time for the arm to report ready after set_mode(1), set_state(0) (s)",
    "max_tracking_error_rad": "fault (set_state(4), stop streaming) when the last servo target and the measured "
                              "joints differ by more than this on any joint (rad)",
}


# Accepted ranges (inclusive), checked by rclpy when the parameter is declared: a value outside
# stops the node at start with the parameter's name and range (the SDK's servo mode takes up to
# 250 Hz; a stale-command watchdog beyond 5 s would let one unrefreshed trajectory run on).
# Every parameter is read once, at start, so all are read-only (a later change would not apply).
BOUNDS: dict[str, tuple[float, float]] = {
    "servo_rate_hz": (1.0, 250.0),
    "joint_state_rate_hz": (1.0, 250.0),
    "gripper_rate_hz": (0.5, 50.0),
    "stale_command_ms": (20.0, 5000.0),
    "gripper_speed_rpm": (1.0, 5000.0),
    "gripper_deadband_pulse": (0.0, 850.0),
    "startup_timeout_s": (0.1, 60.0),
    "max_tracking_error_rad": (0.005, 0.5),
}


def yaml_defaults(path=None) -> dict[str, Any]:
    """The ``xarm_driver.ros__parameters`` mapping of hardware_config/config/xarm_driver.yaml."""
    from causeway_core.paths import config_file

    path = path or config_file("xarm_driver.yaml")
    data = yaml.safe_load(open(path).read())
    try:
        params = data[NODE_NAME]["ros__parameters"]
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: expected {NODE_NAME}: ros__parameters: {{...}}") from exc
    unknown = sorted(set(params) - set(PARAMETER_DESCRIPTIONS))
    missing = sorted(set(PARAMETER_DESCRIPTIONS) - set(params))
    if unknown or missing:
        raise ValueError(f"{path}: unknown parameters {unknown}, missing {missing}")
    return params


def trajectory_points(msg: JointTrajectory) -> list[tuple[list[float], float, list[float]]]:
    """(positions, time_from_start in s, velocities) per point."""
    return [
        (list(pt.positions), float(pt.time_from_start.sec) + 1e-9 * float(pt.time_from_start.nanosec),
         list(pt.velocities))
        for pt in msg.points
    ]


def start_time_on(msg: JointTrajectory, ros_now_s: float, local_now: float) -> float | None:
    """The message's header.stamp on the driver's clock (``local_now`` ↔ ``ros_now_s``); None for a
    zero stamp (JTC: start at receipt)."""
    stamp = float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)
    return None if stamp == 0.0 else local_now + (stamp - ros_now_s)


class XArmDriverNode(LifecycleNode):
    """The ROS shell around :class:`XArmDriverCore`: a lifecycle node (threads: servo + joint states,
    gripper) whose activation is the operator's enable."""

    def __init__(self, api_factory=None) -> None:
        super().__init__(NODE_NAME)
        self.lifecycle_state = "unconfigured"
        defaults = yaml_defaults()
        for name, text in PARAMETER_DESCRIPTIONS.items():
            self.declare_parameter(name, defaults[name], read_only_descriptor(name, defaults[name], text, BOUNDS))
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        self.config = XArmDriverConfig(
            robot_ip=str(p("robot_ip")),
            api_factory=str(p("api_factory")),
            servo_rate_hz=float(p("servo_rate_hz")),
            joint_state_rate_hz=float(p("joint_state_rate_hz")),
            gripper_rate_hz=float(p("gripper_rate_hz")),
            stale_command_s=float(p("stale_command_ms")) / 1000.0,
            enable_gripper=bool(p("enable_gripper")),
            gripper_speed_rpm=float(p("gripper_speed_rpm")),
            gripper_deadband_pulse=float(p("gripper_deadband_pulse")),
            startup_timeout_s=float(p("startup_timeout_s")),
            max_tracking_error_rad=float(p("max_tracking_error_rad")),
        )
        self.core = XArmDriverCore(
            self.config, JointLimits.from_config_files(), api_factory=api_factory, log=self._log
        )
        # Plain (not lifecycle) publishers: the measured joints and the diagnostics go on in every state.
        self.joint_pub = self.create_publisher(JointState, "/joint_states", JOINT_STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        self.create_subscription(JointTrajectory, ARM_TOPIC, self._on_arm, COMMAND_QOS)
        self.create_subscription(JointTrajectory, GRIPPER_TOPIC, self._on_gripper, COMMAND_QOS)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.servo_ticks = 0
        self.servo_overruns = 0
        self._t_started: float | None = None
        self._last_diag: tuple | None = None
        self.create_timer(0.05, self._watch)  # a fault while active → deactivate, diagnostics on change
        self.create_timer(1.0, lambda: self._publish_diagnostics(force=True))

    def _log(self, level: str, msg: str) -> None:
        # One call site per severity: rclpy refuses a call site whose severity changes.
        logger = self.get_logger()
        if level == "info":
            logger.info(msg)
        elif level == "warn":
            logger.warning(msg)
        else:
            logger.error(msg)

    # ------------------------------------------------------------------ lifecycle
    # configure (at start, by main): connect, read, publish the measured joints — nothing moves;
    # activate (the operator: `causeway arm enable`): clean_error, motion_enable, servo mode;
    # a fault while active: set_state(4) at once (the core), then this node deactivates itself and
    # stays inactive — publishing /joint_states and the fault on /diagnostics — until activated.

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.core.connect()
        except SdkFault as exc:
            self.get_logger().error(f"xarm_driver: {exc}")
            return TransitionCallbackReturn.FAILURE
        self._t_started = time.monotonic()
        self._stop.clear()
        self._threads = [
            threading.Thread(target=self._servo_loop, name="xarm-servo", daemon=True),
            threading.Thread(target=self._gripper_loop, name="xarm-gripper", daemon=True),
        ]
        for t in self._threads:
            t.start()
        self._publish_joint_state()
        self.lifecycle_state = "inactive"
        self._publish_diagnostics(force=True)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.core.enable()
        except SdkFault:
            self._publish_diagnostics(force=True)
            return TransitionCallbackReturn.FAILURE
        self.lifecycle_state = "active"
        m = self.core.arm.motion
        self.get_logger().info(
            f"streaming at {self.config.servo_rate_hz:g} Hz (≤ {m.velocity_rad_s:g} rad/s, "
            f"{m.acceleration_rad_s2:g} rad/s^2, {m.jerk_rad_s3:g} rad/s^3; "
            f"tracking error ≤ {self.config.max_tracking_error_rad:g} rad), "
            f"/joint_states at {self.config.joint_state_rate_hz:g} Hz, gripper at {self.config.gripper_rate_hz:g} Hz, "
            f"stale after {self.config.stale_command_s * 1000:.0f} ms"
        )
        self._publish_diagnostics(force=True)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.core.fault is None:
            self.core.disable("deactivated")
        self.lifecycle_state = "inactive"
        self._publish_diagnostics(force=True)
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.close()
        self.lifecycle_state = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.close()
        self.lifecycle_state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def _watch(self) -> None:
        if self.lifecycle_state == "active" and self.core.fault is not None:
            self.get_logger().error(f"fault ({self.core.fault.cause}): motion stays off until `causeway arm enable`")
            self.trigger_deactivate()
        self._publish_diagnostics()

    def diagnostic_status(self) -> DiagnosticStatus:
        core, fault = self.core, self.core.fault
        st = DiagnosticStatus(name=DIAGNOSTIC_NAME, hardware_id=f"xArm 6 at {self.config.robot_ip}")
        if fault is not None:
            st.level = DiagnosticStatus.ERROR
            st.message = (f"fault ({fault.cause}): {fault.detail}; motion off until `causeway arm enable` "
                          "(after clearing the cause)")[:512]
        elif self.lifecycle_state != "active":
            st.level = DiagnosticStatus.WARN
            st.message = f"motion disabled ({self.lifecycle_state}): `causeway arm enable` to enable it"
        else:
            st.level = DiagnosticStatus.OK
            st.message = "enabled: servo mode, streaming trajectories"
        api = core.api
        values = {
            "lifecycle_state": self.lifecycle_state,
            "fault_cause": fault.cause if fault else "",
            "fault_detail": fault.detail if fault else "",
            "controller_error_code": str(getattr(api, "error_code", "")) if api is not None else "",
            "controller_warn_code": str(getattr(api, "warn_code", "")) if api is not None else "",
            "servo_commands": str(core.servo_commands),
            "largest_tracking_error_rad": f"{core.tracking.largest_rad:.4f}",
        }
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        return st

    def _publish_diagnostics(self, force: bool = False) -> None:
        st = self.diagnostic_status()
        key = (bytes(st.level) if isinstance(st.level, (bytes, bytearray)) else st.level, st.message)
        if not force and key == self._last_diag:
            return
        self._last_diag = key
        msg = DiagnosticArray(status=[st])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(msg)

    def close(self) -> None:
        """Stop the threads, then release the arm (mode 0, state 4, disconnect)."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads = []
        if self._t_started is not None:
            elapsed = time.monotonic() - self._t_started
            self._t_started = None
            self.get_logger().info(
                f"ran {elapsed:.1f} s: {self.servo_ticks} servo ticks, {self.core.servo_commands} servo targets, "
                f"{self.core.limited_steps} limited, {self.core.braking_steps} braking, {self.servo_overruns} overruns, "
                f"largest tracking error {self.core.tracking.largest_rad:.4f} rad, "
                f"{self.core.rejected_trajectories} trajectories rejected, {self.core.stale_holds} stale holds"
                + (f", fault: {self.core.fault.cause}" if self.core.fault else "")
            )
        self.core.shutdown()

    # ------------------------------------------------------------------ ROS inputs

    def _on_arm(self, msg: JointTrajectory) -> None:
        now = time.monotonic()
        self.core.on_arm_trajectory(list(msg.joint_names), trajectory_points(msg), now, self._start_time(msg, now))

    def _on_gripper(self, msg: JointTrajectory) -> None:
        now = time.monotonic()
        self.core.on_gripper_trajectory(list(msg.joint_names), trajectory_points(msg), now, self._start_time(msg, now))

    def _start_time(self, msg: JointTrajectory, now: float) -> float | None:
        return start_time_on(msg, self.get_clock().now().nanoseconds * 1e-9, now)

    # ------------------------------------------------------------------ threads

    def _servo_loop(self) -> None:
        """Fixed-rate servo ticks (absolute schedule; a late tick is run at once, a lost one skipped)."""
        dt = 1.0 / self.config.servo_rate_hz
        js_dt = 1.0 / self.config.joint_state_rate_hz
        next_tick = time.monotonic()
        next_js = next_tick + js_dt
        while not self._stop.is_set():
            now = time.monotonic()
            if now < next_tick:
                self._stop.wait(next_tick - now)
                continue
            try:
                self.core.servo_tick(now)
                self.servo_ticks += 1
                if now >= next_js:
                    self._publish_joint_state()
            except Exception as exc:  # noqa: BLE001 - a bug here must stop the arm, not orphan it
                self.core.stop_for_fault("internal_error", f"servo loop raised {type(exc).__name__}: {exc}")
                self._stop.wait(0.1)
            if now >= next_js:
                next_js += js_dt
                if next_js < now:
                    next_js = now + js_dt
            next_tick += dt
            if next_tick < time.monotonic() - dt:
                self.servo_overruns += 1
                next_tick = time.monotonic()

    def _gripper_loop(self) -> None:
        dt = 1.0 / self.config.gripper_rate_hz
        next_tick = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now < next_tick:
                self._stop.wait(next_tick - now)
                continue
            try:
                self.core.gripper_tick(now)
            except Exception as exc:  # noqa: BLE001
                self.core.stop_for_fault("internal_error", f"gripper loop raised {type(exc).__name__}: {exc}")
                self._stop.wait(0.1)
            next_tick = max(next_tick + dt, time.monotonic())

    def _publish_joint_state(self) -> None:
        reading = self.core.read_joints()
        if reading is None:
            return
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = [*ARM_JOINTS, GRIPPER_JOINT]
        msg.position = [float(v) for v in reading.arm] + [float(reading.drive_joint)]
        msg.velocity = [float(v) for v in reading.arm_velocity] + [float(reading.drive_joint_velocity)]
        self.joint_pub.publish(msg)


def main(argv: list[str] | None = None) -> int:
    full = sys.argv if argv is None else [NODE_NAME, *argv]
    rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    stop: dict[str, int | None] = {"signal": None}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = None
    code = 0
    try:
        node = XArmDriverNode()
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:  # connect; motion stays disabled
            code = 1
        else:
            while rclpy.ok() and stop["signal"] is None:
                rclpy.spin_once(node, timeout_sec=0.05)
    except (SdkFault, ValueError, FileNotFoundError) as exc:
        (node.get_logger().error if node else print)(f"xarm_driver: {exc}")
        code = 1
    except ParameterException as exc:  # a parameter out of range: say which
        print(f"xarm_driver: refusing to start: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()
            if stop["signal"] is not None:
                node.get_logger().info(f"stopped ({signal.Signals(stop['signal']).name})")
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
