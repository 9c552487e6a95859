"""``causeway replay BAG --policy CKPT``: re-decode a recorded run offline and compare it with the
commands that were sent — a regression check for a new checkpoint or a code change (issue 8).

The recorded observations go through the policy node's own controller
(:func:`causeway_ros.policy_node.load_controller`: the one
:class:`causeway_core.controller.CausewayController`, schedule Sec. IV-B, write Sec. IV-A /
Eq. 16) and the node's safety envelope, on the bag's clock (log time = the recorder's reception
time; sim time under ``use_sim_time``). :class:`_OfflineNode` does what ``PolicyNode`` does:

* **Ticks** (``_control_tick``): at the log time of every recorded arm message (a motion command
  or a hold), and on a ``1/control_rate_hz`` grid phase-locked to them where the node sent
  nothing (those ticks still step the schedule: N_γ, N_d count ticks).
* **Chunks** (``_inference_loop``): with /causeway/status recorded, each new ``chunk_index`` is a
  chunk swapped in at that status' log time and decoded from the observation the node stamped
  (``observation_to_command`` after its first command), else from the inputs at (swap −
  ``decode_latency``). Without status a chunk is decoded, taking no time, whenever the node asks.
* **Noise**: chunk n after an instruction is decoded with ``chunk_seed(noise_seed, n)``, as the
  node does (policy_node.py), so the same checkpoint and code re-decode the same chunk.
* **Instructions**: at the node's echo of /causeway/instruction in its status; one seen only in
  the status (the node's ``initial_instruction``) from its first status.

Two things the node did are timing the bag does not pin down to the tick, and are taken as
whichever reproduces the recorded command (the policy's outputs never are): which of the newest
two joint states a tick read (the command is logged after the tick read its inputs, and under
use_sim_time on the same /clock step), and, within ``SKIP_AMBIGUITY_S`` of a boundary, how many
actions of a new chunk the node skipped as decoded too late. The report counts both.

Node parameters: ``policy_node.yaml``, overridden by the run parameters in the bag's metadata
(``causeway_run``), overridden by the caller. :mod:`.divergence` compares and decides.
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .divergence import DEFAULT_GRIPPER_TOLERANCE, DEFAULT_TOLERANCE_RAD, DivergenceReport, TickComparison
from .reader import bag_topics, iter_messages, read_run_metadata, resolve_files

JOINT_TOPIC = "/joint_states"
ARM_TOPIC = "/xarm6_traj_controller/joint_trajectory"
GRIPPER_TOPIC = "/xarm_gripper_traj_controller/joint_trajectory"
INSTRUCTION_TOPIC = "/causeway/instruction"
STATUS_TOPIC = "/causeway/status"
OBJECTS_TOPIC = "/causeway/objects"

# How far the swap time and observation stamp read from the bag can be off the node's own clock
# readings: the recorder logs a message when its callback runs (ms late on a loaded CPU), under
# use_sim_time every reading moves in /clock steps (20 ms at the sim's 50 Hz), and a chunk without
# an observation_to_command report gets a joint state's log time instead.
SKIP_AMBIGUITY_S = 0.03
TICK_JOINT_CANDIDATES = 2  # the newest joint state logged at/before a command, and the one before


class RedecodeError(ValueError):
    """The bag or the checkpoint cannot be re-decoded (the message says why and what to do)."""


@dataclass(frozen=True)
class RedecodeConfig:
    """policy: bundle folder to re-decode with. method / gain_profile / noise_seed /
    n_action_steps: override the recorded run's node parameters (None = as recorded).
    tolerance_rad / gripper_tolerance: see :mod:`.divergence`."""

    policy: Path
    device: str = "cpu"
    method: str | None = None
    gain_profile: str | None = None
    noise_seed: int | None = None
    n_action_steps: int | None = None
    tolerance_rad: float = DEFAULT_TOLERANCE_RAD
    gripper_tolerance: float = DEFAULT_GRIPPER_TOLERANCE

    def __post_init__(self) -> None:
        for name, value in (("--tolerance", self.tolerance_rad), ("--gripper-tolerance", self.gripper_tolerance)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite value >= 0, got {value}")


# ---------------------------------------------------------------------------------- the bag

def _msg_class(type_name: str) -> type:
    package, _, name = type_name.split("/")
    return getattr(__import__(f"{package}.msg", fromlist=[name]), name)


@dataclass
class _Recording:
    """The decoded topics (log times in s); images are read from the bag when a chunk needs one."""

    files: list[Path]
    joint_t: list[float] = field(default_factory=list)
    joint_q: list[np.ndarray] = field(default_factory=list)
    joint_c: list[float] = field(default_factory=list)
    image_ns: dict[str, list[int]] = field(default_factory=dict)
    objects_t: list[float] = field(default_factory=list)
    objects: list[dict[str, np.ndarray]] = field(default_factory=list)
    instructions: list[tuple[float, str]] = field(default_factory=list)
    arm: list[tuple[float, np.ndarray | None]] = field(default_factory=list)  # None = hold
    gripper: list[tuple[float, float]] = field(default_factory=list)  # closure 0..1
    status: list[tuple[float, Any]] = field(default_factory=list)
    t_last: float = 0.0

    def image_t(self, cam: str) -> list[float]:
        return [n * 1e-9 for n in self.image_ns[cam]]

    def image(self, cam: str, index: int) -> np.ndarray:
        from mcap.reader import make_reader
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image

        from causeway_ros import ros_conversions as conv

        ns = self.image_ns[cam][index]
        for path in self.files:
            with open(path, "rb") as fh:
                for _s, _c, message in make_reader(fh).iter_messages(topics=[f"/camera/{cam}/image_raw"],
                                                                     start_time=ns, end_time=ns + 1):
                    return conv.image_array(deserialize_message(message.data, Image))
        raise RedecodeError(f"image of camera {cam} at {ns} ns vanished from the bag")


def _read(files: list[Path], cameras: tuple[str, ...]) -> _Recording:
    from rclpy.serialization import deserialize_message

    from causeway_ros import ros_conversions as conv

    image_topics = {f"/camera/{c}/image_raw": c for c in cameras}
    topics = [JOINT_TOPIC, ARM_TOPIC, GRIPPER_TOPIC, INSTRUCTION_TOPIC, STATUS_TOPIC, OBJECTS_TOPIC, *image_topics]
    rec = _Recording(files, image_ns={c: [] for c in cameras})
    classes: dict[str, type] = {}
    for item in iter_messages(files, topics):
        t = item.log_time_ns * 1e-9
        rec.t_last = t
        if item.topic in image_topics:
            rec.image_ns[image_topics[item.topic]].append(item.log_time_ns)
            continue
        msg = deserialize_message(item.data, classes.setdefault(item.type, _msg_class(item.type)))
        if item.topic == JOINT_TOPIC:
            try:
                q, closure = conv.joint_state_arrays(msg)
            except ValueError:
                continue  # the node drops it too
            if np.all(np.isfinite(q)) and math.isfinite(closure):
                rec.joint_t.append(t)
                rec.joint_q.append(q)
                rec.joint_c.append(closure)
        elif item.topic == ARM_TOPIC:
            rec.arm.append((t, np.array(msg.points[-1].positions, dtype=float) if msg.points else None))
        elif item.topic == GRIPPER_TOPIC and msg.points:
            rec.gripper.append((t, float(msg.points[-1].positions[0]) / conv.DRIVE_JOINT_CLOSED))
        elif item.topic == INSTRUCTION_TOPIC:
            rec.instructions.append((t, str(msg.data)))
        elif item.topic == STATUS_TOPIC:
            rec.status.append((t, msg))
        elif item.topic == OBJECTS_TOPIC:
            rec.objects_t.append(t)
            rec.objects.append({str(n): np.array([p.position.x, p.position.y, p.position.z], dtype=float)
                                for n, p in zip(msg.names, msg.poses)
                                if all(math.isfinite(v) for v in (p.position.x, p.position.y, p.position.z))})
    return rec


def node_parameters(files, overrides: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The policy node's parameters for the recorded run (module docstring) and the recorded
    policy checkpoint path ('' if the bag does not say)."""
    import yaml

    from causeway_core.paths import config_file
    from causeway_ros.policy_node import PARAMETERS

    params = {name: default for name, default, _ in PARAMETERS}
    from_file = yaml.safe_load(config_file("policy_node.yaml").read_text())["policy_node"]["ros__parameters"]
    params.update({k: v for k, v in from_file.items() if k in params})
    run = read_run_metadata(files).get("causeway_run", {})
    try:
        recorded = json.loads(run.get("parameters") or "{}")
    except json.JSONDecodeError:
        recorded = {}
    params.update({k: v for k, v in recorded.items() if k in params})
    params.update({k: v for k, v in overrides.items() if v is not None})
    params["image_every_n"] = int(recorded.get("image_every_n", 1))  # the recorder's, not the node's
    return params, str(run.get("policy_checkpoint") or recorded.get("policy") or "")


# ---------------------------------------------------------------------------------- the node, offline

@dataclass
class _Cursor:  # PolicyNode._ChunkCursor
    chunk: np.ndarray
    index: int
    executed: int


class _OfflineNode:
    """What ``PolicyNode`` does per control tick and per chunk, on the bag's clock (no threads)."""

    def __init__(self, controller, rec: _Recording, params: dict[str, Any]):
        from causeway_core.safety import RejectionLog, SafetyConfig, SafetyEnvelope

        self.ctl = controller
        self.rec = rec
        self.dt = 1.0 / float(params["control_rate_hz"])
        self.n_action_steps = int(params["n_action_steps"])
        self.stale_joint_s = float(params["stale_joint_states_ms"]) / 1000.0
        self.stale_image_s = float(params["stale_images_ms"]) / 1000.0
        self.cameras = tuple(params["cameras"])
        self.noise_seed = int(params["noise_seed"])
        self.image_t = {cam: rec.image_t(cam) for cam in self.cameras}
        kin = controller.kinematics
        self.safety = SafetyEnvelope(SafetyConfig.load(), kin.lower, kin.upper, kin.fk, RejectionLog())
        self.cursor: _Cursor | None = None
        self.holding: str | None = None
        self.requested = False
        self.chunk_number = 0  # n of chunk_seed(noise_seed, n)
        self.chunks = 0
        self.plan_errors: list[str] = []
        self.skips_settled = 0  # chunks whose skip the recorded command settled
        self.tick_reads = [0] * TICK_JOINT_CANDIDATES  # ticks that read the newest joint state, the one before

    @staticmethod
    def _before(times: list[float], t: float, inclusive: bool = False) -> int | None:
        i = (bisect.bisect_right(times, t) if inclusive else bisect.bisect_left(times, t)) - 1
        return i if i >= 0 else None

    def snapshot(self, t: float, images: bool, joint_near: float | None = None, joint: int | None = None):
        """PolicyNode._snapshot at t: (RobotObservation, None) or (None, hold cause).

        The newest inputs logged before t; one logged at exactly t counts as not yet received
        (under use_sim_time log times are /clock steps and the node's timer fires on the step,
        before that step's messages are handled; wall-clock bags have no ties). joint_near: the
        node's own stamp of this observation, so the joint state logged nearest to it and the
        other inputs as of then; joint: this joint state."""
        from causeway_core.observation import RobotObservation

        rec = self.rec
        if joint is not None:
            j = joint
        elif joint_near is None:
            j = self._before(rec.joint_t, t)
        else:
            t = max(t, joint_near)
            k = bisect.bisect_left(rec.joint_t, joint_near)
            j = min((i for i in (k - 1, k) if 0 <= i < len(rec.joint_t)),
                    key=lambda i: abs(rec.joint_t[i] - joint_near), default=None)
        if j is None or t - rec.joint_t[j] > self.stale_joint_s:
            return None, "stale_joint_states"
        frames = {}
        for cam in self.cameras:
            k = self._before(self.image_t[cam], t)
            if k is None or t - self.image_t[cam][k] > self.stale_image_s:
                return None, "stale_images"
            if images:
                frames[cam] = rec.image(cam, k)
        o = self._before(rec.objects_t, t)
        objects = rec.objects[o] if o is not None else {}
        return RobotObservation(rec.joint_q[j], rec.joint_c[j], frames, objects, rec.joint_t[j]), None

    def _hold(self, cause: str):
        if self.holding != cause:
            self.holding = cause
            return ("hold", cause)
        return None

    def instruct(self, text: str) -> None:
        try:
            self.ctl.instruct(text)
        except ValueError:
            return  # rejected by the node too; the previous instruction stays
        self.cursor = None
        self.chunk_number = 0

    def _command_error(self, q_base, action, recorded_q: np.ndarray) -> float:
        q = self.ctl.kinematics.apply_ee_delta(q_base, action[:3], action[3:6]).q
        return float(np.max(np.abs(np.asarray(q, dtype=float) - recorded_q)))

    def _tick_joint(self, t: float, recorded_q: np.ndarray | None) -> int | None:
        """The joint state a tick read: the newest logged before t; for a tick that sent
        ``recorded_q``, the newest logged at/before it or the one before, whichever reproduces
        the command (the IK of the action the tick executes) better."""
        rec, cursor = self.rec, self.cursor
        default = self._before(rec.joint_t, t)
        last = self._before(rec.joint_t, t, inclusive=True)
        if (recorded_q is None or last is None or cursor is None or cursor.index >= len(cursor.chunk)
                or self.ctl.instruction is None):
            return default
        action = cursor.chunk[cursor.index]
        candidates = [i for i in range(last, last - TICK_JOINT_CANDIDATES, -1) if i >= 0]
        best = min(candidates, key=lambda i: self._command_error(rec.joint_q[i], action, recorded_q))
        self.tick_reads[last - best] += 1
        return best

    def tick(self, t: float, recorded_q: np.ndarray | None = None):
        """PolicyNode._control_tick: ("cmd", q, closure), ("hold", cause) or None (nothing sent)."""
        obs, cause = self.snapshot(t, images=False, joint=self._tick_joint(t, recorded_q))
        if obs is None:
            return self._hold(cause)
        try:
            self.ctl.observe(obs)
        except KeyError:
            return self._hold("missing_objects")
        if self.ctl.instruction is None:
            return None
        cursor = self.cursor
        if cursor is None or cursor.index >= len(cursor.chunk):
            self.requested = True
            return self._hold("bad_chunk") if cursor is not None else None
        action = cursor.chunk[cursor.index]
        cursor.index += 1
        cursor.executed += 1
        if cursor.executed >= self.n_action_steps:
            self.requested = True
        try:
            q_target, closure, _ = self.ctl.joint_target(obs.joint_positions, action)
        except ValueError:
            return self._hold("non_finite")
        verdict = self.safety.check(obs.joint_positions, q_target, self.dt)
        if not verdict.accepted:
            return self._hold(verdict.cause)
        self.holding = None
        return ("cmd", np.asarray(verdict.command, dtype=float), float(closure))

    def plan(self, t: float, joint_near: float | None = None):
        """PolicyNode._inference_loop's decode at t (None: the node would have had no chunk)."""
        from causeway_core.controller import PlanError, chunk_seed

        self.requested = False
        if self.ctl.instruction is None:
            return None
        obs, cause = self.snapshot(t, images=True, joint_near=joint_near)
        if obs is None:
            self.plan_errors.append(f"t={t:.3f} s: inputs stale ({cause})")
            return None
        try:
            return self.ctl.plan(obs, seed=chunk_seed(self.noise_seed, self.chunk_number))
        except (PlanError, ValueError, FloatingPointError, RuntimeError) as exc:
            self.plan_errors.append(f"t={t:.3f} s: {exc}")
            return None

    def swap(self, plan, t: float, obs_stamp: float | None = None, next_command=None) -> None:
        """Swap ``plan`` in at t, skipping ⌊(t − stamp) / dt⌋ actions as PolicyNode does (stamp:
        the node's, when the bag has it, else the joint state's log time). Within
        SKIP_AMBIGUITY_S of a boundary either neighbouring skip is possible; the one whose first
        action reproduces ``next_command`` = (time, q) of the next recorded tick is taken."""
        age = max(0.0, t - (plan.obs_stamp if obs_stamp is None else obs_stamp)) / self.dt
        skips = {int(age)}
        if age - int(age) < SKIP_AMBIGUITY_S / self.dt and int(age) > 0:
            skips.add(int(age) - 1)
        if int(age) + 1 - age < SKIP_AMBIGUITY_S / self.dt:
            skips.add(int(age) + 1)
        skips = sorted({min(k, len(plan.chunk) - 1) for k in skips})
        skip = min(int(age), len(plan.chunk) - 1)
        if len(skips) > 1 and next_command is not None and next_command[1] is not None:
            obs, _ = self.snapshot(next_command[0], images=False)
            if obs is not None:
                skip = min(skips, key=lambda k: self._command_error(obs.joint_positions, plan.chunk[k],
                                                                     next_command[1]))
                self.skips_settled += 1
        self.cursor = _Cursor(plan.chunk, skip, 0)
        self.chunks += 1
        self.chunk_number += 1


# ---------------------------------------------------------------------------------- timing from the bag

def _tick_times(arm_times: list[float], t_first: float, t_last: float, dt: float) -> list[tuple[float, bool]]:
    """(time, recorded) of every control tick: the recorded arm message times, and a grid of
    period dt phase-locked to them (circular mean of their phases) where the node sent nothing."""
    r = np.asarray(arm_times, dtype=float)
    angle = 2 * np.pi * ((r - r[0]) % dt) / dt
    phase = r[0] + (np.angle(np.exp(1j * angle).mean()) % (2 * np.pi)) / (2 * np.pi) * dt
    taken = set(np.round((r - phase) / dt).astype(int).tolist())
    k0, k1 = int(math.ceil((t_first - phase) / dt)), int(math.floor((t_last - phase) / dt))
    return sorted([(float(t), True) for t in r] + [(phase + k * dt, False) for k in range(k0, k1 + 1) if k not in taken])


@dataclass
class _Swap:
    """A chunk the node swapped in: ``t`` the first status with its chunk_index; ``start`` when its
    decode began (t − decode_latency); ``obs_stamp`` the node's stamp of its observation (first
    command − observation_to_command), None when no status reported it; ``status`` its status."""

    t: float
    start: float
    obs_stamp: float | None
    status: Any


def _chunk_swaps(status: list[tuple[float, Any]], arm_times: list[float], gripper_times: list[float]) -> list[_Swap]:
    """The chunks of the recorded status. The node reads its cursor before its chunk count, so a
    periodic status racing a swap can carry the new index with the old chunk's latency: latency
    and mode come from the last status of each index, which never races."""
    by_index: dict[int, list[tuple[float, Any]]] = {}
    first_index = int(status[0][1].chunk_index) if status else 0
    for t, msg in status:
        if int(msg.chunk_index) > first_index:
            by_index.setdefault(int(msg.chunk_index), []).append((t, msg))
    swaps = []
    for index in sorted(by_index):
        items = by_index[index]
        t_swap, latency = items[0][0], max(0.0, float(items[-1][1].decode_latency))
        own = next(m for _, m in items if abs(float(m.decode_latency) - latency) < 1e-9)
        # The node takes observation_to_command right after the first command's gripper message.
        k = bisect.bisect_right(arm_times, t_swap)
        g = bisect.bisect_left(gripper_times, arm_times[k]) if k < len(arm_times) else len(gripper_times)
        first = gripper_times[g] if g < len(gripper_times) else None
        o2c = [float(m.observation_to_command) for t, m in items
               if first is not None and t > first and m.observation_to_command > 0]
        swaps.append(_Swap(t_swap, t_swap - latency, first - o2c[0] if o2c else None, own))
    return swaps


def _echo_time(status: list[tuple[float, Any]], t: float, text: str) -> float:
    """Log time of the node's first status showing instruction ``text`` at or after t (else t)."""
    i = bisect.bisect_left([s for s, _ in status], t)
    return next((s for s, m in status[i:] if m.instruction == text[:256]), t)


# ---------------------------------------------------------------------------------- entry point

def redecode(bag: str | Path, config: RedecodeConfig) -> DivergenceReport:
    """Re-decode ``bag`` with ``config.policy`` and compare (module docstring, :mod:`.divergence`)."""
    from causeway_ros.bag.provenance import file_sha256
    from causeway_ros.policy_node import load_controller

    files = resolve_files(bag)  # a truncated bag: ValueError naming `causeway bag repair`
    counts = {name: t.message_count for name, t in bag_topics(files).items()}
    params, recorded_policy = node_parameters(files, {
        "method": config.method, "gain_profile": config.gain_profile, "noise_seed": config.noise_seed,
        "n_action_steps": config.n_action_steps})
    cameras = tuple(params["cameras"])
    missing = [t for t in (JOINT_TOPIC, *(f"/camera/{c}/image_raw" for c in cameras), ARM_TOPIC) if not counts.get(t)]
    if missing:
        raise RedecodeError(f"{bag} lacks {missing} (has {sorted(t for t, n in counts.items() if n)}); "
                            "re-decoding needs the joint states, the camera streams and the recorded arm "
                            "commands (`ros2 run causeway_ros recorder` with --image-every-n 1)")
    if not counts.get(INSTRUCTION_TOPIC) and not counts.get(STATUS_TOPIC) and not params.get("initial_instruction"):
        raise RedecodeError(f"{bag} has no instruction: no {INSTRUCTION_TOPIC} or {STATUS_TOPIC} message, "
                            "and no initial_instruction in its run parameters")
    if params["image_every_n"] != 1:
        raise RedecodeError(f"{bag} was recorded with image_every_n={params['image_every_n']}: the node saw "
                            "frames the bag does not hold")
    policy = Path(config.policy)
    try:
        controller, _ = load_controller(
            policy, device=config.device, gain_profile=params.get("gain_profile") or None,
            method=str(params["method"]), n_action_steps=int(params["n_action_steps"]),
            control_dt=1.0 / float(params["control_rate_hz"]), cameras=cameras)
    except Exception as exc:  # noqa: BLE001 - whatever fails in loading, the bundle is unusable
        raise RedecodeError(f"cannot load policy bundle {policy}: {type(exc).__name__}: {exc}") from exc
    recorded_sha = read_run_metadata(files).get("causeway_run", {}).get("policy_checkpoint_sha256") or ""

    rec = _read(files, cameras)
    if not rec.arm:
        raise RedecodeError(f"{bag}: no readable message on {ARM_TOPIC}")
    node = _OfflineNode(controller, rec, params)
    ticks, agreement = _run(node, rec)
    return DivergenceReport.build(
        ticks, config.tolerance_rad, config.gripper_tolerance,
        bag=str(bag), policy=str(policy), recorded_policy=recorded_policy,
        same_checkpoint=(file_sha256(policy) == recorded_sha) if recorded_sha else None,
        parameters={k: params[k] for k in ("method", "gain_profile", "control_rate_hz", "n_action_steps",
                                           "noise_seed", "cameras")},
        chunk_timing="status" if rec.status else "modelled", topic_counts=counts,
        chunks={"recorded": len(agreement["swaps"]) if rec.status else None, "redecoded": node.chunks,
                "plan_errors": len(node.plan_errors), "plan_error_examples": node.plan_errors[:3],
                "compared": agreement["compared"], "phase_agree": agreement["phase"],
                "mode_compared": agreement["mode_compared"], "mode_agree": agreement["mode"], "skips_settled_by_commands": node.skips_settled,
                "ticks_by_joint_state_read": node.tick_reads})


def _run(node: _OfflineNode, rec: _Recording) -> tuple[TickComparison, dict[str, Any]]:
    """Drive ``node`` through the bag's events in time order; compare every tick."""
    motion_times = [t for t, q in rec.arm if q is not None]
    swaps = _chunk_swaps(rec.status, motion_times, [t for t, _ in rec.gripper])
    # Ticks from the node's first trace: its first message, or the first instruction it got.
    t_node = min([rec.arm[0][0]] + [t for t, _ in rec.status[:1]] + [t for t, _ in rec.instructions[:1]])

    instructions = [(_echo_time(rec.status, t, text), text) for t, text in rec.instructions]
    first_status = next(((t, m) for t, m in rec.status if m.instruction), None)
    initial, decoded_before = None, 0
    if first_status and (not instructions or instructions[0][0] > first_status[0]):
        # initial_instruction: chunks decoded before the bag began count towards n of chunk_seed
        initial, decoded_before = first_status[1].instruction, int(rec.status[0][1].chunk_index)
        instructions.insert(0, (first_status[0], initial))

    # Equal log times happen under use_sim_time; the node's timer fires as the clock reaches a
    # tick, before anything else logged then: tick, instruction, decode start, swap.
    events: list[tuple[float, int, str, Any]] = [(t, 1, "instruction", text) for t, text in instructions]
    for swap in swaps:
        t_instr = max((t for t, _ in instructions if t <= swap.t), default=t_node)
        events.append((min(max(swap.start, t_instr), swap.t), 2, "plan", swap))
        events.append((swap.t, 3, "swap", swap))
    events += [(t, 0, "tick", recorded) for t, recorded in _tick_times([t for t, _ in rec.arm], t_node, rec.t_last, node.dt)]
    events.sort(key=lambda e: (e[0], e[1]))

    recorded_at = dict(rec.arm)
    arm_times = [t for t, _ in rec.arm]
    grip_t = [t for t, _ in rec.gripper]
    comparison = TickComparison()
    agreement = {"swaps": swaps, "compared": 0, "mode_compared": 0, "mode": 0, "phase": 0}
    pending = None
    for t, _order, kind, payload in events:
        if kind == "instruction":
            node.instruct(payload)
            if payload == initial and t == instructions[0][0]:
                node.chunk_number = decoded_before
            pending = None
        elif kind == "plan":
            pending = node.plan(t, joint_near=payload.obs_stamp)
        elif kind == "swap":
            plan, pending = pending, None
            if plan is None:
                continue
            i = bisect.bisect_right(arm_times, t)
            node.swap(plan, t, payload.obs_stamp, rec.arm[i] if i < len(rec.arm) else None)
            phase = node.ctl.phase()
            agreement["compared"] += 1
            agreement["phase"] += payload.status.phase == (phase.name if phase is not None else "BARE")
            if payload.status.mode != "hold":  # "hold" says the arm holds, not how the chunk was decoded
                agreement["mode_compared"] += 1
                agreement["mode"] += payload.status.mode == plan.mode
        else:
            recorded_q = recorded_at[t] if payload else "none"
            out = node.tick(t, recorded_q if isinstance(recorded_q, np.ndarray) else None)
            g = _nearest(grip_t, t, node.dt / 2) if isinstance(recorded_q, np.ndarray) else None
            comparison.add(recorded_q, out, rec.gripper[g][1] if g is not None else None)
        if not rec.status and node.requested:  # modelled timing: a chunk is ready at once
            plan = node.plan(t)
            if plan is not None:
                node.swap(plan, t)
    return comparison, agreement


def _nearest(times: list[float], t: float, within: float) -> int | None:
    i = bisect.bisect_left(times, t)
    best = min((j for j in (i - 1, i) if 0 <= j < len(times)), key=lambda j: abs(times[j] - t), default=None)
    return best if best is not None and abs(times[best] - t) <= within else None
