"""``causeway replay BAG --policy CKPT``: re-decode a recorded run offline and compare it with the
commands that were sent — a regression check for a new checkpoint or a code change.

The recorded observations go through the policy node's own controller
(:func:`causeway_ros.policy_node.load_controller`: the one
:class:`causeway_core.controller.CausewayController`, schedule Sec. IV-B, write Sec. IV-A /
Eq. 16) and the node's safety envelope, on the bag's clock (log time = the recorder's reception
time; sim time under ``use_sim_time``). :class:`_OfflineNode` does what ``PolicyNode`` does:

* **Ticks** (``_control_tick``): at the log time of every recorded arm message (a motion command
  or a hold), and on a ``1/control_rate_hz`` grid phase-locked to them where the node sent
  nothing (those ticks still step the schedule: N_γ, N_d count ticks), except a silent slot
  where the node had an action to send: its timer skipped that tick (``would_command``).
* **Chunks** (``_inference_loop``): decoded right after the tick that asks for one (the node's
  inference thread wakes then, so with that tick's schedule step), from the observation the node
  stamped (``observation_to_command`` in /causeway/status, after the chunk's first command);
  swapped in at the first status with its ``chunk_index``, skipping the actions the node
  reports it skipped (``skipped_actions``: their time had passed). Without status, swapped in
  at once (modelled timing).
* **Noise**: chunk n after an instruction is decoded with ``chunk_seed(noise_seed, n)``, as the
  node does (policy_node.py), so the same checkpoint and code re-decode the same chunk.
* **Instructions**: at the node's echo of /causeway/instruction in its status; one only the
  status shows (``initial_instruction``, or a message the recorder missed) from that status.

What the bag does not pin down is timing, never policy output, and is taken as whichever
candidate reproduces the recorded commands: which of the newest two joint states a tick read
(the command is logged after the tick read its inputs); under use_sim_time, where everything on
one /clock step shares a log time, whether a camera frame of the decode's step had arrived;
and whether a swap logged within ``SWAP_LAG_S`` of a tick, just after or just before it (the
recorder's lag, the same /clock step, or a tick that read the cursor before the swap and
published after it), came before it in the node. The report counts these (``swaps_settled_by_commands``,
``ticks_by_joint_state_read``). A swap logged just before the tick that would ask for its chunk,
where that tick's recorded command is the old chunk's next action, came after that tick (a chunk
is decoded after it is asked for, from that tick's schedule step):
``swaps_after_the_tick_that_asked``. The skip at a swap is the node's own (status ``skipped_actions``).

Node parameters: ``policy_node.yaml``, overridden by the run parameters in the bag's metadata
(``causeway_run``), overridden by the caller. :mod:`.divergence` compares and decides.
"""

from __future__ import annotations

import bisect
import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .divergence import DEFAULT_GRIPPER_TOLERANCE, DEFAULT_TOLERANCE_RAD, DivergenceReport, TickComparison
from .reader import bag_topics, iter_messages, read_run_metadata, resolve_files
from .timeline import Swap, chunk_swaps, instructions_taken, missed_echoes, nearest, tick_times

JOINT_TOPIC = "/joint_states"
ARM_TOPIC = "/xarm6_traj_controller/joint_trajectory"
GRIPPER_TOPIC = "/xarm_gripper_traj_controller/joint_trajectory"
INSTRUCTION_TOPIC = "/causeway/instruction"
STATUS_TOPIC = "/causeway/status"
OBJECTS_TOPIC = "/causeway/objects"

# How much later than a tick's command the status of a chunk swapped in before that tick can be
# logged: the recorder logs each message when its callback runs (tens of ms late on a loaded CPU,
# not in the node's order across topics); under use_sim_time both share a /clock step.
SWAP_LAG_S = 0.05
ECHO_LAG_S = 0.2  # the recorder's lag allowed between an instruction message and the node's echo of it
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
    joint_stamp: list[float] = field(default_factory=list)  # header.stamp [s]
    image_ns: dict[str, list[int]] = field(default_factory=dict)
    image_stamp: dict[str, list[float]] = field(default_factory=dict)  # header.stamp [s]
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


def _cdr_header_stamp(data: bytes) -> float:
    """header.stamp [s] of a CDR-serialised message that starts with a std_msgs/Header (an Image),
    read without deserialising its pixels: the 4-byte encapsulation (byte 1: 1 = little endian),
    then builtin_interfaces/Time {int32 sec, uint32 nanosec}."""
    order = "<" if data[1] & 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec + 1e-9 * nanosec


def _read(files: list[Path], cameras: tuple[str, ...]) -> _Recording:
    from rclpy.serialization import deserialize_message

    from causeway_ros import ros_conversions as conv

    image_topics = {f"/camera/{c}/image_raw": c for c in cameras}
    topics = [JOINT_TOPIC, ARM_TOPIC, GRIPPER_TOPIC, INSTRUCTION_TOPIC, STATUS_TOPIC, OBJECTS_TOPIC, *image_topics]
    rec = _Recording(files, image_ns={c: [] for c in cameras}, image_stamp={c: [] for c in cameras})
    classes: dict[str, type] = {}
    for item in iter_messages(files, topics):
        t = item.log_time_ns * 1e-9
        rec.t_last = t
        if item.topic in image_topics:
            rec.image_ns[image_topics[item.topic]].append(item.log_time_ns)
            rec.image_stamp[image_topics[item.topic]].append(_cdr_header_stamp(item.data))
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
                rec.joint_stamp.append(conv.stamp_seconds(msg.header.stamp))
        elif item.topic == ARM_TOPIC:
            rec.arm.append((t, None if is_hold(msg, rec) else np.array(msg.points[-1].positions, dtype=float)))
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


HOLD_LOOKBACK_S = 2.0  # a hold goes to a joint state the node received this recently (log time)


def is_hold(msg, rec: _Recording) -> bool:
    """The node's hold: an empty trajectory (bags recorded before holds became one point) or one point at joints measured
    just before (``ros_conversions.hold_trajectory``: the node's newest /joint_states, equal to
    round-off; which sample it had the bag cannot say, so any of the last ``HOLD_LOOKBACK_S``)."""
    if not msg.points:
        return True
    if len(msg.points) != 1:
        return False
    q = np.asarray(msg.points[0].positions, dtype=float)
    t = rec.t_last
    for i in range(len(rec.joint_t) - 1, -1, -1):
        if t - rec.joint_t[i] > HOLD_LOOKBACK_S:
            break
        if q.shape == rec.joint_q[i].shape and np.allclose(q, rec.joint_q[i], rtol=0.0, atol=1e-9):
            return True
    return False


def node_parameters(files, overrides: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The policy node's parameters for the recorded run (module docstring) and the recorded
    policy checkpoint path ('' if the bag does not say)."""
    import yaml

    from causeway_core.paths import config_file
    from causeway_core.safety import SafetyConfig
    from causeway_ros.policy_node import parameter_defaults_and_bounds

    params, _bounds = parameter_defaults_and_bounds(SafetyConfig.load())
    from_file = yaml.safe_load(config_file("policy_node.yaml").read_text())["policy_node"]["ros__parameters"]
    params.update({k: v for k, v in from_file.items() if k in params})
    run = read_run_metadata(files).get("causeway_run", {})
    try:
        recorded = json.loads(run.get("parameters") or "{}")
    except json.JSONDecodeError:
        recorded = {}
    params.update({k: v for k, v in recorded.items() if k in params})
    if recorded and "unknown_instruction" not in recorded:
        params["unknown_instruction"] = "bare"  # recorded before the parameter existed: unknown text ran bare
    params.update({k: v for k, v in overrides.items() if v is not None})
    params["image_every_n"] = int(recorded.get("image_every_n", 1))  # the recorder's, not the node's
    return params, str(run.get("policy_checkpoint") or recorded.get("policy") or "")


# ---------------------------------------------------------------------------------- the node, offline

def _skip(plan, swap) -> int:
    """Actions of ``plan`` the node skipped when it swapped the chunk in (status ``skipped_actions``)."""
    return min(int(swap.status.skipped_actions), len(plan.chunk) - 1)


@dataclass
class _Cursor:  # PolicyNode._ChunkCursor
    chunk: np.ndarray
    index: int
    skipped: int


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
        self.initial_instruction = str(params.get("initial_instruction") or "")
        self.hold_unknown = str(params.get("unknown_instruction", "hold")) == "hold"
        self.unknown_hold = False  # PolicyNode._unknown_hold
        self.image_t = {cam: rec.image_t(cam) for cam in self.cameras}
        kin = controller.kinematics
        self.safety = SafetyEnvelope(SafetyConfig.load(), kin.lower, kin.upper, kin.fk, RejectionLog())
        self.cursor: _Cursor | None = None
        self.holding: str | None = None
        self.requested = False  # a chunk was asked for and is not decoded yet
        self.pending = False  # PolicyNode._plan_pending: asked for or decoding, until swapped in
        self.chunk_number = 0  # n of chunk_seed(noise_seed, n)
        self.chunks = 0
        self.plan_errors: list[str] = []
        self.swaps_settled = 0  # chunks whose decode or swap order the recorded commands settled
        self.swaps_postponed = 0  # swaps logged before the tick that asked for their chunk (see _run)
        self.input_gaps = 0  # snapshots the node found fresh whose inputs look stale in the bag (snapshot)
        self.tick_reads = [0] * TICK_JOINT_CANDIDATES  # ticks that read the newest joint state, the one before
        self.timer_skips = 0  # silent grid slots where the node had an action to send (see would_command)

    @staticmethod
    def _before(times: list[float], t: float, inclusive: bool = False) -> int | None:
        i = (bisect.bisect_right(times, t) if inclusive else bisect.bisect_left(times, t)) - 1
        return i if i >= 0 else None

    def snapshot(self, t: float, images: bool, joint_near: float | None = None, joint: int | None = None,
                 frames_at_t: bool = False, fresh_in_node: bool = False):
        """PolicyNode._snapshot at t: (RobotObservation, None) or (None, hold cause).

        The newest inputs logged before t; one logged at exactly t counts as not yet received
        (under use_sim_time log times are /clock steps and the node's timer fires on the step,
        before that step's messages are handled; wall-clock bags have no ties). joint_near: the
        node's own stamp of this observation, so the joint state logged nearest to it and the
        other inputs as of then; joint: this joint state; frames_at_t: camera frames logged at
        exactly t (the latest snapshot time) count as received.

        fresh_in_node: the recording shows the node found its inputs fresh here (it sent a motion
        command, or decoded the chunk a status reports). Staleness is judged on receive times, and
        the recorder's differ from the node's by its lag (hundreds of ms on a loaded CPU), so the
        node's verdict stands: the newest inputs are taken however old they look in the bag, and the
        tick counts in ``input_gaps``."""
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
        stale = None
        if j is None or t - rec.joint_t[j] > self.stale_joint_s or abs(t - rec.joint_stamp[j]) > self.stale_joint_s:
            stale = "stale_joint_states"  # received, or stamped, too long ago (PolicyNode._snapshot)
        frames = {}
        for cam in self.cameras:
            k = self._before(self.image_t[cam], t, inclusive=frames_at_t)
            if (k is None or t - self.image_t[cam][k] > self.stale_image_s
                    or abs(t - rec.image_stamp[cam][k]) > self.stale_image_s):
                stale = stale or "stale_images"  # received, or stamped, too long ago (PolicyNode._snapshot)
            if images and k is not None:
                frames[cam] = rec.image(cam, k)
        if stale is not None:
            if not fresh_in_node or j is None or (images and len(frames) < len(self.cameras)):
                return None, stale
            self.input_gaps += 1
        o = self._before(rec.objects_t, t)
        objects = rec.objects[o] if o is not None else {}
        return RobotObservation(rec.joint_q[j], rec.joint_c[j], frames, objects, rec.joint_t[j]), None

    def _hold(self, cause: str):
        self.safety.reset_motion()  # PolicyNode._hold: the arm stops, the next command starts from rest
        if self.holding != cause:
            self.holding = cause
            return ("hold", cause)
        return None

    def instruct(self, text: str) -> None:
        try:
            update = self.ctl.instruct(text)
        except ValueError:
            return  # rejected by the node too; the previous instruction stays
        self.unknown_hold = update.task is None and self.hold_unknown
        self.cursor = None
        self.chunk_number = 0
        self.requested = self.pending = False  # a decode for the old instruction is dropped

    def _request(self) -> None:  # PolicyNode._request_plan
        if not self.pending:
            self.pending = self.requested = True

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

    def asks_at_next_tick(self) -> bool:
        """A tick now that executes an action asks for the next chunk (the ``_request`` calls of
        :meth:`tick`): no chunk yet, the chunk used up, or its last action to execute."""
        cursor = self.cursor
        return (cursor is None or cursor.index >= len(cursor.chunk)
                or cursor.index + 1 - cursor.skipped >= self.n_action_steps)

    def old_chunk_sent(self, tick, plans: list, swap) -> bool:
        """The recorded command of ``tick`` = (time, q) is the chunk in use's next action rather than
        the first action of ``plans`` (the swap's chunk, decoded as of its start): the tick ran on
        the old chunk, so a swap logged just before it came after it in the node."""
        cursor = self.cursor
        if cursor is None or cursor.index >= len(cursor.chunk):
            return False
        first = min(self.command_error(tick[0], plan.chunk[_skip(plan, swap)], tick[1]) for plan in plans)
        return self.command_error(tick[0], cursor.chunk[cursor.index], tick[1]) < first

    def would_command(self) -> bool:
        """A tick now would send something: an action of the chunk in use, or a new hold. The node
        stays silent at a tick only before its first chunk or while it holds for an unchanged
        cause, so a silent grid slot where this is true is a tick the node's timer did not run
        (an rclpy timer delayed past its next period skips it on a starved CPU), and is skipped."""
        cursor = self.cursor
        return (self.ctl.instruction is not None and self.holding is None and cursor is not None
                and cursor.index < len(cursor.chunk))

    def tick(self, t: float, recorded_q: np.ndarray | None = None):
        """PolicyNode._control_tick: ("cmd", q, closure), ("hold", cause) or None (nothing sent)."""
        obs, cause = self.snapshot(t, images=False, joint=self._tick_joint(t, recorded_q),
                                   fresh_in_node=recorded_q is not None)
        if obs is None:
            return self._hold(cause)
        try:
            self.ctl.observe(obs)
        except KeyError:
            return self._hold("missing_objects")
        if self.ctl.instruction is None:
            self.holding = None  # idle with fresh inputs: a start-up hold is over (PolicyNode)
            return None
        if self.unknown_hold:
            return self._hold("unknown_instruction")
        cursor = self.cursor
        if cursor is None or cursor.index >= len(cursor.chunk):
            self._request()
            return self._hold("bad_chunk") if cursor is not None else None
        action = cursor.chunk[cursor.index]
        cursor.index += 1
        if cursor.index - cursor.skipped >= self.n_action_steps:  # actions of this chunk executed
            self._request()
        try:
            q_target, closure, converged = self.ctl.joint_target(obs.joint_positions, action)
        except ValueError:
            return self._hold("non_finite")
        verdict = self.safety.check_target(obs.joint_positions, q_target, self.dt, converged)
        if not verdict.accepted:
            return self._hold(verdict.cause)
        self.holding = None
        return ("cmd", np.asarray(verdict.command, dtype=float), float(closure))

    def plans(self, t: float, joint_near: float | None = None, decoded_in_node: bool = False) -> list:
        """PolicyNode._inference_loop's decode at t ([]: the node would have had no chunk). Two
        candidates when a camera frame is logged on the snapshot's own /clock step (sim time):
        the bag cannot say whether it had reached the node; :meth:`settle_swap` picks one.
        decoded_in_node: a status shows the node swapping in a chunk decoded from this snapshot,
        so its inputs were fresh there (:meth:`snapshot`)."""
        from causeway_core.controller import PlanError, chunk_seed

        self.requested = False
        if self.ctl.instruction is None or self.unknown_hold:
            self.pending = False
            return []
        t_obs = t if joint_near is None else max(t, joint_near)
        tie = any(self._before(ts, t_obs) != self._before(ts, t_obs, inclusive=True) for ts in self.image_t.values())
        out = []
        for frames_at_t in (False, True) if tie else (False,):
            obs, cause = self.snapshot(t, images=True, joint_near=joint_near, frames_at_t=frames_at_t,
                                       fresh_in_node=decoded_in_node)
            if obs is None:
                self.plan_errors.append(f"t={t:.3f} s: inputs stale ({cause})")
                self.pending = False
                return []
            try:
                out.append(self.ctl.plan(obs, seed=chunk_seed(self.noise_seed, self.chunk_number)))
            except (PlanError, ValueError, FloatingPointError, RuntimeError) as exc:
                self.plan_errors.append(f"t={t:.3f} s: {exc}")
                self.requested = True  # the node holds and tries again
                return []
        return out

    def modelled_skip(self, plan, t: float) -> int:
        """Actions of ``plan`` PolicyNode skips when swapping it in at t, for a bag without status
        (which reports the node's own count): ⌊(t − joint state's log time) / dt⌋."""
        return min(int(max(0.0, t - plan.obs_stamp) // self.dt), len(plan.chunk) - 1)

    def command_error(self, t: float, action, recorded_q) -> float:
        """How well executing ``action`` at the tick t reproduces ``recorded_q`` (inf: no command)."""
        if not isinstance(recorded_q, np.ndarray):
            return math.inf
        last = self._before(self.rec.joint_t, t, inclusive=True)
        if last is None:
            return math.inf
        return min(self._command_error(self.rec.joint_q[i], action, recorded_q)
                   for i in range(last, last - TICK_JOINT_CANDIDATES, -1) if i >= 0)

    def settle_swap(self, plans: list, swap, t: float, this_q, next_tick) -> tuple[Any, bool, int]:
        """(plan, swapped in before the tick at t?, skip) for a chunk swapped in at t; the skip is
        the node's own (status ``skipped_actions``). The clock decides unless the bag cannot: two
        candidate decodes (:meth:`plans`), a swap logged within ``SWAP_LAG_S`` of a recorded tick,
        after or before it (``this_q``: either came first in the node); then the recorded commands
        of this tick and the next (``next_tick`` = (time, q)) decide. Counted in ``swaps_settled``."""
        tied = isinstance(this_q, np.ndarray)
        options = [(plan, first, _skip(plan, swap)) for plan in plans
                   for first in ((False, True) if tied else (False,))]
        if len(options) == 1 or next_tick is None:
            return options[0]
        cursor = self.cursor
        old = cursor.chunk[cursor.index] if cursor is not None and cursor.index < len(cursor.chunk) else None

        def error(option) -> float:
            plan, first, k = option
            if first:  # this tick runs new[k], the next one new[k+1]
                nxt = plan.chunk[min(k + 1, len(plan.chunk) - 1)]
                return max(self.command_error(t, plan.chunk[k], this_q), self.command_error(next_tick[0], nxt, next_tick[1]))
            e_this = (self.command_error(t, old, this_q) if old is not None else math.inf) if tied else 0.0
            return max(e_this, self.command_error(next_tick[0], plan.chunk[k], next_tick[1]))

        self.swaps_settled += 1
        return min(options, key=error)

    def swap(self, plan, t: float, skip: int) -> None:
        """PolicyNode swaps ``plan`` in at t, its first ``skip`` actions skipped."""
        self.cursor = _Cursor(plan.chunk, skip, skip)
        self.chunks += 1
        self.chunk_number += 1
        self.pending = self.requested = False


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
    params["n_action_steps"] = controller.config.n_action_steps  # 0 (the bundle's) resolved
    recorded_sha = read_run_metadata(files).get("causeway_run", {}).get("policy_checkpoint_sha256") or ""

    rec = _read(files, cameras)
    if not rec.arm:
        raise RedecodeError(f"{bag}: no readable message on {ARM_TOPIC}")
    missed = missed_echoes(rec.status, rec.instructions, [t for t, q in rec.arm if q is not None], ECHO_LAG_S)
    if missed:
        t, text, n = missed[0]
        raise RedecodeError(f"{bag}: the recorder missed the policy node's status when it took the instruction "
                            f"{text[:80]!r} (log time {t:.3f} s; {n} arm commands follow it before a status shows "
                            f"it), so the chunks decoded for it cannot be placed; record with the recorder "
                            f"subscribed to {STATUS_TOPIC} before instructing")
    node = _OfflineNode(controller, rec, params)
    ticks, agreement = _run(node, rec)
    return DivergenceReport.build(
        ticks, config.tolerance_rad, config.gripper_tolerance,
        bag=str(bag), policy=str(policy), recorded_policy=recorded_policy,
        same_checkpoint=(file_sha256(policy) == recorded_sha) if recorded_sha else None,
        parameters={k: params[k] for k in ("method", "gain_profile", "control_rate_hz", "n_action_steps",
                                           "noise_seed", "cameras")},
        chunk_timing="status" if rec.status else "modelled", topic_counts=counts, input_gaps=node.input_gaps,
        chunks={"recorded": len(agreement["swaps"]) if rec.status else None, "redecoded": node.chunks,
                "plan_errors": len(node.plan_errors), "plan_error_examples": node.plan_errors[:3],
                "compared": agreement["compared"], "phase_agree": agreement["phase"],
                "mode_compared": agreement["mode_compared"], "mode_agree": agreement["mode"], "swaps_settled_by_commands": node.swaps_settled,
                "swaps_after_the_tick_that_asked": node.swaps_postponed,
                "ticks_by_joint_state_read": node.tick_reads, "ticks_the_node_skipped": node.timer_skips})


def _run(node: _OfflineNode, rec: _Recording) -> tuple[TickComparison, dict[str, Any]]:
    """Drive ``node`` through the bag's events in time order (module docstring); compare every tick."""
    motion_times = [t for t, q in rec.arm if q is not None]
    swaps = chunk_swaps(rec.status, motion_times, [t for t, _ in rec.gripper])
    # Ticks from the node's first trace: its first message, or the first instruction it got.
    t_node = min([rec.arm[0][0]] + [t for t, _ in rec.status[:1]] + [t for t, _ in rec.instructions[:1]])

    instructions, from_status = instructions_taken(rec.status, rec.instructions)
    if not instructions and node.initial_instruction:  # neither status nor message: the run parameter
        instructions = [(t_node, node.initial_instruction)]
    # The bag began after the node took its instruction (its initial_instruction): the chunks it
    # decoded before count towards n of chunk_seed.
    first = rec.status[0] if rec.status else None
    decoded_before = (int(first[1].chunk_index) if first and instructions and instructions[0][0] == first[0]
                      and instructions[0][0] in from_status else 0)

    # Equal log times happen under use_sim_time; the node's timer fires as the clock reaches a
    # tick, usually before anything else logged then: tick, instruction, swap (a swap on a
    # recorded tick's step is settled by the recorded command, below).
    events: list[tuple[float, int, str, Any]] = [(t, 1, "instruction", text) for t, text in instructions]
    events += [(swap.t, 2, "swap", swap) for swap in swaps]
    events += [(t, 0, "tick", recorded) for t, recorded in tick_times([t for t, _ in rec.arm], t_node, rec.t_last, node.dt)]
    events.sort(key=lambda e: (e[0], e[1]))

    recorded_at = dict(rec.arm)
    ticks = [(t, recorded) for t, _o, kind, recorded in events if kind == "tick"]
    tick_t = [t for t, _ in ticks]
    grip_t = [t for t, _ in rec.gripper]
    swap_t = [swap.t for swap in swaps]
    comparison = TickComparison()
    agreement = {"swaps": swaps, "compared": 0, "mode_compared": 0, "mode": 0, "phase": 0}
    ready: list = []  # the decoded chunk (candidates) awaiting its swap
    settled: dict[int, tuple[Any, bool, int]] = {}  # swap index -> (plan, before its tick, skip)

    def next_recorded_tick(t: float):
        i = bisect.bisect_right(tick_t, t)
        while i < len(ticks) and not ticks[i][1]:
            i += 1
        return (ticks[i][0], recorded_at[ticks[i][0]]) if i < len(ticks) else None

    swapped: set[int] = set()
    deferred: set[int] = set()  # swaps logged just before a recorded tick: settled at that tick
    postponed: dict[float, int] = {}  # tick time -> swap logged just before the tick that asked for its chunk

    def do_swap(plan, index: int, t: float, skip: int) -> None:
        swap = swaps[index]
        swapped.add(index)
        node.swap(plan, t, skip)
        phase = node.ctl.phase()
        agreement["compared"] += 1
        agreement["phase"] += swap.status.phase == (phase.name if phase is not None else "BARE")
        if swap.status.mode != "hold":  # "hold" says the arm holds, not how the chunk was decoded
            agreement["mode_compared"] += 1
            agreement["mode"] += swap.status.mode == plan.mode

    for t, _order, kind, payload in events:
        if kind == "instruction":
            node.instruct(payload)
            if t == instructions[0][0] and payload == instructions[0][1]:
                node.chunk_number = decoded_before
            ready = []
        elif kind == "swap":
            index = bisect.bisect_left(swap_t, t)
            while swaps[index] is not payload:
                index += 1
            if index in swapped:
                continue  # swapped in before its tick, below
            following = next_recorded_tick(t)
            tick_follows = (following is not None and isinstance(following[1], np.ndarray)
                            and following[0] - t <= SWAP_LAG_S)
            candidates = ready or node.plans(payload.start, joint_near=payload.stamp_for(payload.start),
                                             decoded_in_node=True)
            if (not ready and candidates and tick_follows and node.asks_at_next_tick()
                    and node.old_chunk_sent(following, candidates, payload)):
                postponed[following[0]] = index  # its chunk is asked for at that tick: swapped in after it
                continue
            ready = []
            if not candidates:  # (a chunk not asked for at a tick, e.g. ~/resume, is decoded as of its start)
                continue
            if index not in settled and tick_follows:
                ready = candidates  # that tick may have read the cursor before the swap in the node
                deferred.add(index)
                continue
            plan, _first, skip = settled.get(index) or node.settle_swap(candidates, payload, t, None, following)
            do_swap(plan, index, t, skip)
        else:
            if not payload and node.would_command():
                node.timer_skips += 1
                continue
            recorded_q = recorded_at[t] if payload else "none"
            motion = isinstance(recorded_q, np.ndarray)
            k = bisect.bisect_left(swap_t, t)
            late = k - 1 if k - 1 in deferred and k - 1 not in swapped else None  # logged before this tick
            k = late if late is not None else k if k < len(swaps) and swap_t[k] - t <= SWAP_LAG_S else None
            if ready and motion and k is not None and k not in settled:
                settled[k] = node.settle_swap(ready, swaps[k], t, recorded_q, next_recorded_tick(t))
                if settled[k][1]:
                    do_swap(settled[k][0], k, t, settled[k][2])
                    ready = []
            out = node.tick(t, recorded_q if motion else None)
            if late in settled and late not in swapped:  # the node ran this tick on the old chunk, then swapped
                do_swap(settled[late][0], late, t, settled[late][2])
                ready = []
            g = nearest(grip_t, t, node.dt / 2) if motion else None
            comparison.add(recorded_q, out, rec.gripper[g][1] if g is not None else None)
        if node.requested:
            if rec.status:
                k = postponed.get(t, bisect.bisect_left(swap_t, t))
                ready = node.plans(t, joint_near=swaps[k].stamp_for(t) if k < len(swaps) else None,
                                   decoded_in_node=k < len(swaps))
            else:  # modelled timing: the chunk is ready at once
                for plan in node.plans(t)[:1]:
                    node.swap(plan, t, node.modelled_skip(plan, t))
        if t in postponed:
            swap = swaps[index := postponed.pop(t)]
            candidates = ready or node.plans(swap.start, joint_near=swap.stamp_for(swap.start), decoded_in_node=True)
            if candidates:
                plan, _first, skip = node.settle_swap(candidates, swap, t, None, next_recorded_tick(t))
                do_swap(plan, index, t, skip)
                node.swaps_postponed += 1
            ready = []
    return comparison, agreement
