"""``ros2 run causeway_ros policy_node``: the frozen policy + Causeway on the xArm 6 (DESIGN.md §4-5).

A thin shell over :class:`causeway_core.controller.CausewayController` — the same class the
evaluation harness runs. Threads:

* ROS callbacks (single-threaded executor) only store the newest message of each input;
* the control timer (``control_rate_hz``, 10 Hz) checks freshness, steps the schedule, takes the
  next action of the current chunk, IK → safety envelope → publishes one-point trajectories on
  the arm and gripper controllers' topics;
* an inference thread decodes the next chunk (bare, or with the write) whenever the control loop
  asks for one, so a slow Causeway chunk never stalls the arm: the loop keeps streaming the
  current chunk and swaps in the new one when it is ready, skipping the actions whose time
  passed while it was decoded.

Decoding is reproducible: the n-th chunk after an instruction is decoded with the noise seed
``causeway_core.controller.chunk_seed(noise_seed, n)`` (n restarts at 0 on every instruction;
/causeway/status ``chunk_index`` counts all chunks since start), so a fresh node fed a recorded
session (``causeway replay BAG``) draws the same noise, and ``causeway replay BAG --policy CKPT``
re-decodes the same chunks offline. A seed from the observation stamp would not do: which
/joint_states sample the inference thread sees is a race.

Holding (a one-point trajectory to the last measured joints, reached in one control period:
Jazzy's JointTrajectoryController discards an empty trajectory) happens on
stale joint states or images, while the write steers by an object pose measured longer ago than
``stale_objects_ms`` (tag_localizer's stamps; cause ``stale_objects``), on an IK target that did not converge, on an instruction that names no task (``unknown_instruction: hold``,
the default; ``bare`` runs the bare policy on it, as the sim's islands study does), on a non-finite chunk, when the chunk runs out,
between ``~/stop`` and ``~/resume``, and while the own xArm driver's /diagnostics status is not OK (a
latched fault or motion disabled: cause ``driver_fault``, until ``causeway arm enable``), and while the
graph has a second publisher of /joint_states or another publisher of the arm (or gripper) command
topic (``competing_publisher``: a joint_state_publisher GUI, a replay with ``--live``, a second
policy; checked once a second — the node neither trusts mixed joint states nor fights another
commander). Every rejection is counted in /causeway/status and logged once per
cause.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, qos_profile_sensor_data
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from causeway_msgs.msg import ObjectPoses, Status
from causeway_core.observation import RobotObservation
from causeway_core.safety import RejectionLog, SafetyConfig, SafetyEnvelope
from causeway_ros import ros_conversions as conv
from causeway_ros.gripper_command import INTERFACES, ActionGripper, TrajectoryGripper
from causeway_ros.node_main import spin_node
from causeway_ros.parameters import read_only_descriptor

COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# The own xArm driver's DiagnosticStatus (causeway_ros.xarm_driver.DIAGNOSTIC_NAME; kept here so the
# node does not import the driver): anything but OK — a latched fault, motion disabled — holds the arm.
DRIVER_DIAGNOSTIC_NAME = "xarm_driver: arm"
INSTRUCTION_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
MAX_INSTRUCTION_CHARS = 512

# (name, default, description); the stale watchdogs' defaults here only type them: the declared
# defaults are safety.yaml's (parameter_defaults_and_bounds).
PARAMETERS: tuple[tuple[str, object, str], ...] = (
    ("policy", "", "policy bundle folder (LeRobot checkpoint + reentry/ + causeway.yaml)"),
    ("device", "cpu", "torch device for the policy: cpu, cuda, cuda:0 ..."),
    ("method", "causeway", "causeway: engage the write after a switch; bare: never (baseline)"),
    ("gain_profile", "", "gain profile in hardware_config/config/gains.yaml ('' = the bundle's)"),
    ("control_rate_hz", 10.0, "rate of streamed commands (one policy action per tick)"),
    ("n_action_steps", 0, "actions executed from a chunk before the next one is decoded (0 = the bundle's, "
                          "config.json n_action_steps)"),
    ("stale_joint_states_ms", 250.0, "hold when /joint_states arrived, or was stamped (header.stamp, node clock), "
                                     "longer ago than this (default and upper bound: safety.yaml's stale_joint_states_s)"),
    ("stale_images_ms", 500.0, "hold when any camera image arrived, or was stamped (header.stamp, node clock), "
                               "longer ago than this (default and upper bound: safety.yaml's stale_images_s)"),
    ("stale_objects_ms", 2000.0, "hold while the write steers by an object pose measured (ObjectPoses.measured) "
                                 "longer ago than this (default and upper bound: safety.yaml's stale_objects_s)"),
    ("cameras", ["front", "wrist"], "camera names; topics /camera/<name>/image_raw"),
    ("initial_instruction", "", "instruction to start with ('' = wait for /causeway/instruction)"),
    ("status_rate_hz", 2.0, "minimum /causeway/status rate (also published on every chunk)"),
    ("noise_seed", 0, "base seed of the decoding noise (chunk n after an instruction: chunk_seed(noise_seed, n))"),
    ("unknown_instruction", "hold", "hold: an instruction naming no task of the library holds the arm until a "
                                    "known one comes (the robot); bare: run the bare policy on it (the sim's "
                                    "islands study)"),
    ("gripper_interface", "trajectory", "trajectory: JointTrajectory on /xarm_gripper_traj_controller/joint_trajectory "
                                        "(the sim, the own xarm_driver); action: control_msgs/GripperCommand on "
                                        "gripper_action (UFACTORY's xarm_ros2, whose gripper trajectory controller "
                                        "is a fake)"),
    ("gripper_action", "/xarm_gripper/gripper_action", "GripperCommand action server (gripper_interface action)"),
    ("gripper_max_effort", 10.0, "GripperCommand goal max_effort (gripper_interface action)"),
    ("gripper_deadband_rad", 0.05, "a new GripperCommand goal only when the drive_joint target moves this far "
                                   "(gripper_interface action; the server runs every goal to its end)"),
)
# Accepted ranges (inclusive), checked by rclpy when the parameter is declared: a value outside
# stops the node at start with the parameter's name and range.
BOUNDS: dict[str, tuple[float, float]] = {
    "control_rate_hz": (1.0, 100.0),
    "n_action_steps": (0, 1000),
    "status_rate_hz": (0.1, 50.0),
    "gripper_max_effort": (0.0, 1000.0),
    "gripper_deadband_rad": (0.001, 0.85),
    "noise_seed": (0, 2**31 - 1),
}
# The stale watchdogs: safety.yaml's thresholds are their defaults and their upper bounds (a
# parameter may tighten a watchdog, never loosen it past the envelope's; a 1e9 ms one is none);
# the lower bound is one 100 Hz tick.
STALE_WATCHDOGS = {"stale_joint_states_ms": "stale_joint_states_s", "stale_images_ms": "stale_images_s",
                   "stale_objects_ms": "stale_objects_s"}


def parameter_defaults_and_bounds(safety: SafetyConfig) -> tuple[dict[str, object], dict[str, tuple[float, float]]]:
    """The declared defaults and ranges, the stale watchdogs' taken from ``safety``."""
    defaults = {name: default for name, default, _text in PARAMETERS}
    bounds = dict(BOUNDS)
    for param, key in STALE_WATCHDOGS.items():
        limit_ms = 1000.0 * float(getattr(safety, key))
        defaults[param] = limit_ms
        bounds[param] = (10.0, max(10.0, limit_ms))
    return defaults, bounds
METHODS = ("causeway", "bare")
# A stale pose this close to the TCP is one the arm itself hides from the camera (the hand over the
# button, at the bowl): the write keeps steering by it rather than holding with the tag still hidden.
OWN_OCCLUSION_RADIUS_M = 0.20
UNKNOWN_INSTRUCTION = ("hold", "bare")


def load_controller(path, device: str = "cpu", gain_profile: str | None = None, method: str = "causeway",
                    n_action_steps: int = 0, control_dt: float = 0.1, cameras: tuple[str, ...] = ("front", "wrist")):
    """The node's :class:`CausewayController` for the bundle at ``path``, and the bundle (also what
    ``causeway replay --policy`` re-decodes with). n_action_steps 0: the bundle's."""
    from causeway_core.bundle import load_bundle, resolve_n_action_steps
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.controller import CausewayController, ControllerConfig
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.tasks import load_task_library

    library = load_task_library()
    basin = load_basin_config()
    bundle = load_bundle(path, library, basin, device=device, gain_profile=gain_profile)
    config = ControllerConfig(method=method, n_action_steps=resolve_n_action_steps(n_action_steps, bundle),
                              control_dt=control_dt, cameras=cameras)
    controller = CausewayController(bundle.policy, XArm6Kinematics(), library, bundle.reentry, bundle.gains,
                                    bundle.schedule_config(load_schedule_config()), bundle.basin_config, config)
    return controller, bundle


@dataclass
class _ChunkCursor:
    chunk: np.ndarray  # (H, 7)
    index: int  # next action to execute
    skipped: int  # actions skipped at the swap-in: their time had passed (reported in the status)
    plan: object  # causeway_core.controller.Plan
    first_command_latency: float | None = None  # obs stamp -> first command of this chunk [s]


class PolicyNode(Node):
    def __init__(self, controller_factory=None) -> None:
        super().__init__("policy_node")
        safety_config = SafetyConfig.load()
        defaults, bounds = parameter_defaults_and_bounds(safety_config)
        for name, _default, text in PARAMETERS:
            self.declare_parameter(name, defaults[name], read_only_descriptor(name, defaults[name], text, bounds))
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        if p("method") not in METHODS:
            raise ValueError(f"parameter method must be one of {list(METHODS)}, got {p('method')!r}")
        if p("unknown_instruction") not in UNKNOWN_INSTRUCTION:
            raise ValueError(f"parameter unknown_instruction must be one of {list(UNKNOWN_INSTRUCTION)}, "
                             f"got {p('unknown_instruction')!r}")
        self.hold_unknown = p("unknown_instruction") == "hold"
        if p("gripper_interface") not in INTERFACES:
            raise ValueError(f"parameter gripper_interface must be one of {list(INTERFACES)}, "
                             f"got {p('gripper_interface')!r}")
        self.dt = 1.0 / float(p("control_rate_hz"))
        self.stale_joint_s = float(p("stale_joint_states_ms")) / 1000.0
        self.stale_image_s = float(p("stale_images_ms")) / 1000.0
        self.stale_object_s = float(p("stale_objects_ms")) / 1000.0
        self.cameras = tuple(p("cameras"))
        self.noise_seed = int(p("noise_seed"))

        self.rejections = RejectionLog(report=lambda cause, detail: self.get_logger().warning(f"[{cause}] {detail}"))
        self.controller = (controller_factory or self._load_controller)()
        self.n_action_steps = self.controller.config.n_action_steps
        self.kin = self.controller.kinematics
        self.safety = SafetyEnvelope(
            safety_config, self.kin.lower, self.kin.upper, self.kin.fk, self.rejections
        )

        self._lock = threading.Lock()
        self._joint: tuple[np.ndarray, float, float, float] | None = None  # q, closure, receive time, header stamp
        self._images: dict[str, tuple[np.ndarray, float, float]] = {}  # image, receive time, header stamp
        self._objects: dict[str, np.ndarray] = {}
        self._objects_measured: dict[str, float] = {}  # node-clock time of each measured pose (tag_localizer)
        self._cursor: _ChunkCursor | None = None
        self._stopped = False
        self._unknown_hold = False  # the instruction names no task and unknown_instruction is hold
        self._driver_fault: str | None = None  # the driver's last non-OK diagnostics message
        self._competing: str | None = None  # a second /joint_states publisher or another commander (graph check)
        self._holding_reason: str | None = None
        self._last_message = ""
        self._chunks = 0
        self._chunks_since_instruction = 0  # n of chunk_seed(noise_seed, n)
        self._plan_requested = threading.Event()
        self._plan_pending = False  # a decode is asked for or running: ticks do not ask again
        self._plan_serial = 0  # bumped on a new instruction: plans of older instructions are dropped
        self._shutdown = threading.Event()

        # Best effort (newest sample only) matches both a reliable publisher (joint_state_broadcaster,
        # xarm_driver, sim_node) and a best-effort one; a reliable subscription would miss the latter.
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, qos_profile_sensor_data)
        for cam in self.cameras:
            self.create_subscription(
                Image, f"/camera/{cam}/image_raw", lambda m, c=cam: self._on_image(c, m), qos_profile_sensor_data
            )
        self.create_subscription(ObjectPoses, "/causeway/objects", self._on_objects, 10)
        self.create_subscription(String, "/causeway/instruction", self._on_instruction, INSTRUCTION_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, COMMAND_QOS)
        self.arm_pub = self.create_publisher(JointTrajectory, "/xarm6_traj_controller/joint_trajectory", COMMAND_QOS)
        self.gripper = (TrajectoryGripper(self, COMMAND_QOS, self.dt) if p("gripper_interface") == "trajectory" else
                        ActionGripper(self, str(p("gripper_action")), float(p("gripper_max_effort")),
                                      float(p("gripper_deadband_rad"))))
        self.status_pub = self.create_publisher(Status, "/causeway/status", COMMAND_QOS)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_timer(self.dt, self._control_tick)
        self.create_timer(1.0 / float(p("status_rate_hz")), lambda: self._publish_status())
        self.create_timer(1.0, self._check_publishers)
        self._inference = threading.Thread(target=self._inference_loop, name="causeway-inference", daemon=True)
        self._inference.start()
        first = str(p("initial_instruction"))
        if first:
            self._apply_instruction(first)
        self.get_logger().info(
            f"policy_node ready: method={self.controller.config.method}, {1 / self.dt:.0f} Hz, "
            f"{self.n_action_steps} actions/chunk"
        )

    # ------------------------------------------------------------------ setup

    def _load_controller(self):
        path = str(self.get_parameter("policy").value)
        if not path:
            raise ValueError("parameter 'policy' (policy bundle folder) is required")
        controller, bundle = load_controller(
            path, device=str(self.get_parameter("device").value),
            gain_profile=str(self.get_parameter("gain_profile").value) or None,
            method=str(self.get_parameter("method").value),
            n_action_steps=int(self.get_parameter("n_action_steps").value),
            control_dt=self.dt, cameras=tuple(self.get_parameter("cameras").value),
        )
        self.get_logger().info(f"loaded {path} (gains '{bundle.gain_profile}', tasks {sorted(bundle.reentry)})")
        return controller

    # ------------------------------------------------------------------ inputs (store only)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q, closure = conv.joint_state_arrays(msg)
            if not (np.all(np.isfinite(q)) and math.isfinite(closure)):
                raise ValueError("non-finite joint state")
        except ValueError as exc:
            self.rejections.record("non_finite", f"bad /joint_states: {exc}")
            return
        with self._lock:
            self._joint = (q, closure, self._now(), conv.stamp_seconds(msg.header.stamp))

    def _on_image(self, camera: str, msg: Image) -> None:
        try:
            img = conv.image_array(msg)
        except ValueError as exc:
            self.rejections.record("stale_images", f"bad image on {camera}: {exc}")
            return
        with self._lock:
            self._images[camera] = (img, self._now(), conv.stamp_seconds(msg.header.stamp))

    def _on_objects(self, msg: ObjectPoses) -> None:
        objs, measured = {}, {}
        stamps = list(msg.measured) if len(msg.measured) == len(msg.names) else None  # else: poses that do not age
        for i, (name, pose) in enumerate(zip(msg.names, msg.poses)):
            p = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=float)
            if np.all(np.isfinite(p)):
                objs[str(name)] = p
                if stamps is not None:
                    measured[str(name)] = conv.stamp_seconds(stamps[i])
        with self._lock:
            self._objects, self._objects_measured = objs, measured

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        """The own driver's status: a fault (ERROR) or motion disabled (WARN) holds until it is OK
        again (an operator's ``causeway arm enable``); then the node re-plans from the current state."""
        for st in msg.status:
            if st.name != DRIVER_DIAGNOSTIC_NAME:
                continue
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            ok = level == DiagnosticStatus.OK[0]
            with self._lock:
                before, self._driver_fault = self._driver_fault, None if ok else (st.message or "driver not OK")
                if before is not None and ok:
                    self._cursor = None  # resume from where the arm is, not from a chunk decoded before
            if before is None and not ok:
                self.get_logger().warning(f"driver reports: {st.message} — holding")
            elif before is not None and ok:
                self.get_logger().info("driver OK again: resuming")
                self._request_plan()

    def _check_publishers(self) -> None:
        """``competing_publisher``: more than one publisher of /joint_states, or a publisher of the
        arm / gripper command topics besides this node (the graph, once a second)."""
        found = []
        n = self.count_publishers("/joint_states")
        if n > 1:
            found.append(f"{n} publishers on /joint_states")
        topics = [self.arm_pub.topic_name] + ([self.gripper.publisher.topic_name]
                                              if isinstance(self.gripper, TrajectoryGripper) else [])
        for topic in topics:
            others = self.count_publishers(topic) - 1
            if others > 0:
                found.append(f"{others} other publisher(s) on {topic}")
        before, self._competing = self._competing, "; ".join(found) or None
        if self._competing and not before:
            self.get_logger().error(f"{self._competing}: holding until the graph has one of each")
        elif before and not self._competing:
            self.get_logger().info("one publisher of each again: resuming")
            with self._lock:
                self._cursor = None  # re-plan from where the arm is
            self._request_plan()

    def _on_instruction(self, msg: String) -> None:
        self._apply_instruction(msg.data)

    def _apply_instruction(self, text: str) -> None:
        if len(text) > MAX_INSTRUCTION_CHARS:
            self._last_message = f"instruction of {len(text)} characters rejected (limit {MAX_INSTRUCTION_CHARS})"
            self.get_logger().warning(self._last_message)
            self._publish_status(instruction=text)
            return
        try:
            update = self.controller.instruct(text)
        except ValueError as exc:
            self._last_message = f"instruction rejected: {exc}"
            self._publish_status(instruction=text)
            return
        with self._lock:
            self._unknown_hold = update.task is None and self.hold_unknown
            self._plan_serial += 1
            self._chunks_since_instruction = 0
            # Re-plan under the new instruction at the next control tick, after its schedule step:
            # the first chunk after a switch is decided by that step (bare inside S_B(g), else the
            # write; Sec. IV-B), as in the evaluation harness, not by a race with the timer.
            self._cursor = None
        self._last_message = ("unknown instruction: holding until one names a task (unknown_instruction: hold)"
                              if self._unknown_hold else update.reason)
        self.get_logger().info(
            f"instruction {text[:80]!r} -> {update.task.name if update.task else 'unknown'}: {self._last_message}"
        )
        self._publish_status(instruction=text)

    # ------------------------------------------------------------------ services

    def _on_stop(self, request, response):
        self._stopped = True
        self._hold("stopped", "~/stop called")
        response.success, response.message = True, "holding until ~/resume"
        return response

    def _on_resume(self, request, response):
        self._stopped = False
        self._unknown_hold = False  # the instruction names no task and unknown_instruction is hold
        with self._lock:
            self._cursor = None
        self._request_plan()
        response.success, response.message = True, "resumed; re-planning from the current state"
        return response

    # ------------------------------------------------------------------ control loop

    def _snapshot(self) -> RobotObservation | None:
        """The newest inputs if all are fresh, else None (and a hold)."""
        now = self._now()
        with self._lock:
            joint, images, objects = self._joint, dict(self._images), dict(self._objects)
        if joint is None or now - joint[2] > self.stale_joint_s:
            self._hold("stale_joint_states", "no /joint_states" if joint is None else
                       f"/joint_states {1000 * (now - joint[2]):.0f} ms old")
            return None
        # The measurement's own time, on the node's clock (sim time under use_sim_time): a sample
        # stamped longer ago than the watchdog (a replayed bag, a lagging driver) or ahead of it by
        # as much (a publisher on another clock) is stale however recently it arrived.
        if abs(now - joint[3]) > self.stale_joint_s:
            self._hold("stale_joint_states", f"/joint_states stamped {1000 * abs(now - joint[3]):.0f} ms "
                       f"{'in the past' if now >= joint[3] else 'in the future'} of the node's clock")
            return None
        for cam in self.cameras:
            if cam not in images or now - images[cam][1] > self.stale_image_s:
                self._hold("stale_images", f"camera {cam} " + ("silent" if cam not in images else
                           f"{1000 * (now - images[cam][1]):.0f} ms old"))
                return None
            # As for the joints: an image taken long ago is stale however late it was delivered
            # (a frame queued behind a starved executor, a replayed bag).
            if abs(now - images[cam][2]) > self.stale_image_s:
                self._hold("stale_images", f"camera {cam} stamped {1000 * abs(now - images[cam][2]):.0f} ms "
                           f"{'in the past' if now >= images[cam][2] else 'in the future'} of the node's clock")
                return None
        return RobotObservation(
            joint_positions=joint[0], gripper_closure=joint[1],
            images={c: images[c][0] for c in self.cameras}, object_positions=objects, stamp=joint[2],
        )

    def _stale_objects(self, obs: RobotObservation) -> str:
        """Why the object the write steers by is too old to steer by ('' when it is not): its pose was
        measured (ObjectPoses.measured) longer ago than stale_objects_ms. Poses that do not age (ground
        truth, a scene file) and objects nothing steers by (the bare policy drives) never hold."""
        with self._lock:
            measured = dict(self._objects_measured)
        if not measured:  # poses that do not age: nothing to check (no FK on the control tick)
            return ""
        now = self._now()
        with self._lock:
            objects = dict(self._objects)
        tcp = None
        for name in self.controller.objects_in_use(obs):
            if name in measured and now - measured[name] > self.stale_object_s:
                if tcp is None:
                    tcp, _ = self.kin.fk(obs.joint_positions)
                if np.linalg.norm(objects[name] - tcp) < OWN_OCCLUSION_RADIUS_M:
                    continue  # the hand is at it: its own arm hides the tag (holding would keep it hidden)
                return (f"{name!r} last measured {now - measured[name]:.1f} s ago (> {self.stale_object_s:.1f} s): "
                        "holding until it is seen again")
        return ""

    def _hold(self, cause: str, detail: str) -> None:
        """Stop at the last measured joints (a one-point trajectory: JTC discards empty ones), once
        per cause. Before any /joint_states, and before the first instruction, this node has
        commanded nothing, so nothing is sent (a hold would preempt whatever else the controller is
        executing — an operator's homing move after a restart); the cause is still counted."""
        if self._holding_reason != cause:
            with self._lock:
                joint = self._joint
            if joint is not None and self.controller.instruction is not None:
                self.arm_pub.publish(conv.hold_trajectory(joint[0], self.dt))
            self._holding_reason = cause
        self.safety.reset_motion()  # the arm stops: the next command accelerates from rest
        self.rejections.record(cause, detail)

    def _control_tick(self) -> None:
        if self._stopped:
            return
        driver_fault = self._driver_fault
        if driver_fault is not None:
            self._hold("driver_fault", f"xarm_driver: {driver_fault}")
            return
        competing = self._competing
        if competing is not None:
            self._hold("competing_publisher", competing)
            return
        obs = self._snapshot()
        if obs is None:
            return
        stale = self._stale_objects(obs)
        if stale:
            self._hold("stale_objects", stale)
            return
        try:
            self.controller.observe(obs)  # one schedule step per control step (Sec. IV-B)
        except KeyError as exc:  # the task's reference object has no pose (yet): nothing safe to do
            self._hold("missing_objects", f"no pose on /causeway/objects: {exc}")
            return
        with self._lock:
            cursor = self._cursor
        if self.controller.instruction is None:
            self._holding_reason = None  # inputs fresh, nothing to do: idle (a start-up hold cause is over)
            return
        if self._unknown_hold:
            self._hold("unknown_instruction", f"{self.controller.instruction[:80]!r} names no task: holding "
                       "(unknown_instruction:=bare runs the bare policy on it)")
            return
        if cursor is None or cursor.index >= len(cursor.chunk):
            if cursor is not None:
                self._hold("bad_chunk", "chunk ran out before the next one was decoded")
            self._request_plan()
            return
        action = cursor.chunk[cursor.index]
        cursor.index += 1
        if cursor.index - cursor.skipped >= self.n_action_steps:  # actions of this chunk executed
            self._request_plan()
        try:
            q_target, closure, converged = self.controller.joint_target(obs.joint_positions, action)
        except ValueError as exc:
            self._hold("non_finite", str(exc))
            return
        verdict = self.safety.check_target(obs.joint_positions, q_target, self.dt, converged)  # ik_failed: hold
        if not verdict.accepted:
            self._hold(verdict.cause, verdict.detail)
            return
        self._holding_reason = None
        self.arm_pub.publish(conv.arm_trajectory(verdict.command, self.dt))
        self.gripper.send(closure)
        if cursor.first_command_latency is None:
            cursor.first_command_latency = self._now() - cursor.plan.obs_stamp

    # ------------------------------------------------------------------ inference thread

    def _request_plan(self) -> None:
        """Ask the inference thread for a chunk, unless one is already asked for or decoding: a
        decode slower than a tick must not be followed by a second one that replaces its chunk
        after one action (that would make the command stream depend on decode timing)."""
        with self._lock:
            if self._plan_pending:
                return
            self._plan_pending = True
        self._plan_requested.set()

    def _plan_done(self) -> None:
        with self._lock:
            self._plan_pending = False

    def _inference_loop(self) -> None:
        from causeway_core.controller import PlanError, chunk_seed

        while not self._shutdown.is_set():
            if not self._plan_requested.wait(timeout=0.1):
                continue
            self._plan_requested.clear()
            if (self._stopped or self.controller.instruction is None or self._unknown_hold or self._driver_fault
                    or self._competing):
                self._plan_done()
                continue
            obs = self._snapshot()
            if obs is None:
                self._plan_done()
                continue
            with self._lock:
                serial, number = self._plan_serial, self._chunks_since_instruction
            try:
                plan = self.controller.plan(obs, seed=chunk_seed(self.noise_seed, number))
            except (PlanError, ValueError) as exc:
                self._hold("bad_chunk", f"no usable chunk: {exc}")
                time.sleep(self.dt)
                self._plan_requested.set()
                continue
            except Exception as exc:  # noqa: BLE001 - the arm must hold, the node must live
                self._hold("bad_chunk", f"decode raised {type(exc).__name__}: {exc}")
                self.get_logger().error(f"decode failed: {exc!r}")
                time.sleep(self.dt)
                self._plan_requested.set()
                continue
            if plan.fallback:
                self._last_message = plan.fallback
            skip = min(int(max(0.0, self._now() - plan.obs_stamp) // self.dt), len(plan.chunk) - 1)  # time passed
            with self._lock:
                self._plan_pending = False
                if serial != self._plan_serial:
                    continue  # an instruction arrived while decoding: this chunk is for the old one
                self._cursor = _ChunkCursor(plan.chunk, skip, skip, plan)
                self._chunks += 1
                self._chunks_since_instruction += 1
            self._publish_status(plan=plan)

    # ------------------------------------------------------------------ status

    def _publish_status(self, plan=None, instruction: str | None = None) -> None:
        msg = Status()
        msg.stamp = self.get_clock().now().to_msg()
        ctl = self.controller
        text = instruction if instruction is not None else (ctl.instruction or "")
        msg.instruction = text[:256]
        task = ctl.task if instruction is None or ctl.instruction == instruction else None
        msg.target_task = task.name if task else ""
        msg.instruction_known = task is not None
        with self._lock:  # one snapshot: the cursor, its chunk's number and the joint state belong together
            cursor, chunk_index, joint = self._cursor, self._chunks, self._joint
            objects = dict(self._objects)
            first_command_latency = cursor.first_command_latency if cursor is not None else None
            skipped = cursor.skipped if cursor is not None else 0
        plan = plan or (cursor.plan if cursor else None)
        phase = ctl.phase()
        if self._stopped or self._holding_reason:
            msg.mode = "hold"
        elif ctl.instruction is None:
            msg.mode = "idle"
        else:
            msg.mode = plan.mode if plan is not None else "bare"
        msg.phase = phase.name if phase is not None else "BARE"
        step = plan.schedule if plan is not None else None
        if step is not None:
            if step.e_p is not None:
                msg.position_error = [float(x) for x in step.e_p]
            if step.e_perp is not None:
                msg.approach_error = [float(x) for x in step.e_perp]
            msg.roll_error = float(step.r or 0.0)
        if first_command_latency is not None:
            msg.observation_to_command = float(first_command_latency)
        if plan is not None:
            msg.channel_names = list(plan.gains)
            msg.channel_gains = [float(v) for v in plan.gains.values()]
            msg.write_norm = float(plan.write_norm)
            msg.decode_latency = float(plan.latency_s)
        if joint is not None and task is not None:
            try:
                obs = RobotObservation(joint[0], joint[1], {}, objects, joint[2])  # receive time, as _snapshot
                msg.in_entry_basin, failing = ctl.in_entry_basin(obs)
                msg.basin_violations = list(failing)
            except (KeyError, ValueError):
                pass
        msg.chunk_index = chunk_index
        msg.skipped_actions = skipped
        msg.rejection_causes, msg.rejection_counts = self.rejections.as_lists()
        msg.rate_limited_commands = self.rejections.rate_limited
        msg.message = self._last_message[:512]
        self.status_pub.publish(msg)

    def destroy_node(self):
        if isinstance(self.gripper, ActionGripper):
            self.get_logger().info(f"gripper goals on {self.gripper.action_name}: {self.gripper.counts}")
        self._shutdown.set()  # the inference thread must be out of rclpy before the node goes
        if self._inference.is_alive():
            self._inference.join(timeout=10.0)
        return super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return spin_node(PolicyNode, "policy_node", argv)


if __name__ == "__main__":
    sys.exit(main())
