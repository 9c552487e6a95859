"""A recorded session reproduces its command stream — replayed over DDS into a FRESH
policy node (separate processes, installed executables), and re-decoded offline through the
node's controller (``causeway replay BAG --policy CKPT``).

One session is recorded for the module: a fake xArm in this process (tests/support/fake_robot.py:
a still arm, constant camera frames) with the hand above the plate, the installed policy_node
with an UNTRAINED flow-head development bundle (iterative decoding: every chunk depends on its
noise seed) and the recorder. "press the button" engages the write: the hand is outside the
button's entry basin. The arm does not move, so every command is a function of the decoded
action alone and a reproduced command is equal to round-off, not merely close.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from support.fake_robot import HOME_Q, FakeRobot

REPO = Path(__file__).resolve().parents[2]
INSTALL = REPO / "ros2_ws" / "install"
POLICY_NODE = INSTALL / "causeway_ros" / "lib" / "causeway_ros" / "policy_node"
PARAMS = REPO / "hardware_config" / "config" / "policy_node.yaml"
INSTRUCTION = "press the button"
HAND_ABOVE_PLATE = (0.27, 0.30, 0.15)  # m, link_base: outside the button's S_B(g)
ARM = "/xarm6_traj_controller/joint_trajectory"
GRIPPER = "/xarm_gripper_traj_controller/joint_trajectory"
INPUTS = ("/joint_states", "/camera/front/image_raw", "/camera/wrist/image_raw", "/causeway/objects",
          "/causeway/instruction")
SAME_RAD = 1e-6  # two commands are the same command (float round-off between processes: ~1e-12)
N_ACTIONS = 8  # actions executed per chunk (n_action_steps there)

pytestmark = [pytest.mark.ros, pytest.mark.models]
slow = pytest.mark.slow  # the tests on the recorded session (the recording takes ~20 s on 2 cores)


def _isolated_env(tmp: Path) -> dict[str, str]:
    ros_home = tmp / "ros_home"
    ros_home.mkdir(exist_ok=True)
    # tests/conftest.py gives test i of this process domain 1 + (7 pid + i) % 100; i stays far below 53.
    return dict(os.environ, ROS_DOMAIN_ID=str(1 + (os.getpid() * 7 + 53) % 100),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_HOME=str(ros_home), ROS_LOG_DIR=str(ros_home / "log"),
                RCUTILS_LOGGING_BUFFERED_STREAM="0")


def _start_node(bundle: Path, env: dict, log: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([str(POLICY_NODE), "--ros-args", "--params-file", str(PARAMS), "-p", f"policy:={bundle}",
                             "-p", "device:=cpu", *extra], env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen, timeout: float = 20) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _hand_above_plate() -> list[float]:
    from causeway_core.kinematics import XArm6Kinematics

    kin = XArm6Kinematics()
    _, R = kin.fk(np.array(HOME_Q))
    ik = kin.ik(np.array(HAND_ABOVE_PLATE, float), R, np.array(HOME_Q))
    assert ik.converged
    return [float(x) for x in ik.q]


def _is_hold(msg) -> bool:
    """The node's hold: one point at the measured joints (the still arm's, here)."""
    return len(msg.points) == 1 and np.allclose(msg.points[0].positions, _still_q(), rtol=0, atol=1e-9)


def _still_q(cache: list = []) -> list[float]:  # noqa: B006 - computed once
    if not cache:
        cache.append(_hand_above_plate())
    return cache[0]


def _moves(arm_cmds) -> list[tuple[float, np.ndarray]]:
    return [(t, np.array(m.points[-1].positions)) for t, m in arm_cmds if m.points and not _is_hold(m)]


@pytest.fixture(scope="module")
def session(dev_bundle, tmp_path_factory):
    """Record 48 commands of the node after the instruction (~6 s): (bag, isolated env, bundle)."""
    if not POLICY_NODE.is_file():
        pytest.skip("policy_node is not installed (scripts/build_ws.sh)")
    tmp = tmp_path_factory.mktemp("session")
    env = _isolated_env(tmp)
    saved = dict(os.environ)
    os.environ.update(env)  # the FakeRobot (this process) joins the same isolated domain
    node = _start_node(dev_bundle, env, tmp / "policy_node.log")
    robot = FakeRobot(q=_hand_above_plate())
    recorder = None
    bag = tmp / "run" / "bag"
    try:
        log = lambda: (tmp / "policy_node.log").read_text()  # noqa: E731
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() >= 1 or node.poll() is not None,
                                120), log()
        assert node.poll() is None, log()
        recorder = subprocess.Popen(  # after the node is up: the bag holds no minutes of start-up
            [sys.executable, "-m", "causeway_ros.recorder", "--bag-dir", str(bag), "--policy-checkpoint",
             str(dev_bundle), "--run-parameters", json.dumps({"policy": str(dev_bundle), "method": "causeway"})],
            env=env, stdout=open(tmp / "recorder.log", "w"), stderr=subprocess.STDOUT)
        # The recorder gets the node's topics (its 2 Hz status) before the instruction: on a loaded
        # CPU discovery matched them a second after the robot's, and a bag without the node's echo
        # of the instruction cannot place its chunks.
        recorder_log = lambda: (tmp / "recorder.log").read_text()  # noqa: E731
        assert robot.spin_until(lambda: "first message on /causeway/status" in recorder_log(), 60), recorder_log()
        # ... and its subscription to the instruction is matched to this publisher (CI once
        # recorded no /causeway/instruction at all: the message went out before the match).
        assert robot.spin_until(lambda: robot.instruction_pub.get_subscription_count() >= 2, 60), recorder_log()
        robot.spin_for(1.0)
        robot.instruct(INSTRUCTION)
        assert robot.spin_until(lambda: _moves(robot.arm_cmds), 60), log()
        # ~5 s of commands at 10 Hz; longer when decodes outrun the chunks (a loaded CPU holds between them)
        assert robot.spin_until(lambda: len(_moves(robot.arm_cmds)) >= 48, 60), log()
    finally:
        robot.close()
        _stop(node)
        if recorder is not None:
            _stop(recorder, 30)
        os.environ.clear()
        os.environ.update(saved)
    yield bag, env, dev_bundle


def _rewritten(bag: Path, out: Path, log_time) -> Path:
    """The bag with every message logged at ``log_time(message)`` instead (None: dropped; a topic
    left with no message is not declared either)."""
    from causeway_ros.bag.reader import bag_topics, iter_messages, read_run_metadata, resolve_files
    from causeway_ros.bag.writer import BagWriter, TopicInfo

    files = resolve_files(bag)
    kept = sorted(((t, m) for m in iter_messages(files) if (t := log_time(m)) is not None), key=lambda tm: tm[0])
    writer = BagWriter(out, run_metadata={"causeway_run": read_run_metadata(files)["causeway_run"]})
    for topic in bag_topics(files).values():
        if any(m.topic == topic.name for _, m in kept):
            writer.add_topic(TopicInfo(topic.name, topic.type, topic.offered_qos_profiles))
    for t, m in kept:
        writer.write(m.topic, m.data, t)
    writer.close()
    return out


def _without(bag: Path, out: Path, topics: tuple[str, ...], from_ns: float = -math.inf,
             before_ns: float = math.inf) -> Path:
    """The bag without the messages on ``topics`` logged in [from_ns, before_ns) (all by default)."""
    return _rewritten(bag, out, lambda m: None if m.topic in topics and from_ns <= m.log_time_ns < before_ns
                      else m.log_time_ns)


def _other_checkpoint(bundle: Path, out: Path) -> Path:
    """The same bundle with its UNTRAINED weights drawn from another seed."""
    import torch

    from causeway_core.policies.sim_vla import SimVLAConfig, SimVLAPolicy

    shutil.copytree(bundle, out)
    torch.manual_seed(1)
    SimVLAPolicy(SimVLAConfig.from_pretrained(bundle)).save_pretrained(out)
    return out


@slow
def test_offline_redecode_reproduces_the_recording_and_shows_a_change(session, tmp_path):
    from causeway_ros.bag.redecode import RedecodeConfig, redecode

    bag, _env, bundle = session
    same = redecode(bag, RedecodeConfig(policy=bundle, tolerance_rad=SAME_RAD, gripper_tolerance=SAME_RAD))
    assert same.passed, same.summary()
    assert same.same_checkpoint is True
    c = same.commands
    assert c["matched"] == c["recorded"] >= 40 and c["recorded_only"] == c["redecoded_only"] == 0, same.summary()
    assert same.joint_error_rad["max"] <= SAME_RAD and same.gripper_error["max"] <= SAME_RAD
    ch = same.chunks
    assert ch["compared"] == ch["recorded"] >= 5 and ch["phase_agree"] == ch["compared"], same.summary()
    # A chunk swapped in while the node holds (its decode outran the chunk on a loaded CPU) has
    # status mode "hold", which says nothing about how it was decoded.
    assert ch["mode_compared"] >= 1 and ch["mode_agree"] == ch["mode_compared"], same.summary()

    # What the check is for: another checkpoint, another gain profile -> divergence, exit 1.
    other = redecode(bag, RedecodeConfig(policy=_other_checkpoint(bundle, tmp_path / "other")))
    gains = redecode(bag, RedecodeConfig(policy=bundle, gain_profile="pi05"))  # gains 8-32x below flow's
    for report in (other, gains):
        assert not report.passed and report.joint_error_rad["median"] > report.tolerance_rad, report.summary()
        assert report.diverging > 0.5 * report.commands["recorded"]
    assert other.same_checkpoint is False and gains.same_checkpoint is True

    # Without /causeway/status the chunk timing is modelled: a chunk is ready when asked for, so
    # the re-decode also commands on the ticks the node spent decoding.
    modelled = redecode(_without(bag, tmp_path / "no_status", ("/causeway/status",)), RedecodeConfig(policy=bundle))
    assert modelled.chunk_timing == "modelled", modelled.summary()
    # A chunk every N_ACTIONS commands, and one more if the last tick asked for one.
    assert 0 <= modelled.chunks["redecoded"] - math.ceil(modelled.commands["redecoded"] / N_ACTIONS) <= 1, \
        modelled.summary()
    assert modelled.commands["matched"] >= c["recorded"] - 2, modelled.summary()


def _retimed(bag: Path, out: Path, retime: dict[tuple[str, int], int | None]) -> Path:
    """The bag with the message (topic, log time) of each ``retime`` key logged at its value instead
    (None: dropped)."""
    return _rewritten(bag, out, lambda m: retime.get((m.topic, m.log_time_ns), m.log_time_ns))


def _swaps(files) -> list[tuple[int, object]]:
    """(log time, status) of the first status of every chunk after the first."""
    from rclpy.serialization import deserialize_message

    from causeway_msgs.msg import Status
    from causeway_ros.bag.reader import iter_messages

    status = [(m.log_time_ns, deserialize_message(m.data, Status)) for m in iter_messages(files, ["/causeway/status"])]
    return [(t, msg) for (t, msg), (_, before) in zip(status[1:], status) if msg.chunk_index > before.chunk_index]


def _decodes(monkeypatch, bag: Path, bundle: Path):
    """Re-decode ``bag``: (report, for each chunk swapped in, the number of control steps
    (``observe``) before its decode)."""
    from causeway_core.controller import CausewayController
    from causeway_ros.bag.redecode import RedecodeConfig, _OfflineNode, redecode

    steps, decoded_after, swapped = [0], {}, []
    observe, plan, swap = CausewayController.observe, CausewayController.plan, _OfflineNode.swap

    def counted_observe(self, obs):
        steps[0] += 1
        return observe(self, obs)

    def counted_plan(self, obs, seed=None):
        out = plan(self, obs, seed)
        decoded_after[id(out)] = steps[0]
        return out

    def counted_swap(self, chunk_plan, t, skip):
        swapped.append(decoded_after[id(chunk_plan)])
        return swap(self, chunk_plan, t, skip)

    monkeypatch.setattr(CausewayController, "observe", counted_observe)
    monkeypatch.setattr(CausewayController, "plan", counted_plan)
    monkeypatch.setattr(_OfflineNode, "swap", counted_swap)
    report = redecode(bag, RedecodeConfig(policy=bundle, tolerance_rad=SAME_RAD, gripper_tolerance=SAME_RAD))
    monkeypatch.undo()
    return report, swapped


@slow
def test_redecode_settles_swaps_logged_before_the_tick_that_preceded_them(session, tmp_path, monkeypatch):
    """A tick reads the chunk cursor, then computes and publishes its command; on a loaded CPU the
    inference thread can swap the next chunk in and publish its status in between, so the bag
    logs the swap before a command made from the old chunk (CI, 2026-12-16: one chunk shifted by
    an action, 10 of 48 commands diverged). Here the first status of every chunk after the first is
    moved to 10 ms before the recorded tick that preceded its swap. That tick either ran on the old
    chunk after asking for the new one (a decode slower than a tick: the recorded commands settle
    the order) or is the tick that asked for it: then the chunk came after it and is decoded from
    that tick's schedule step, as the node did (CI, 2026-12-17: decoded one step early, 10 of 48
    diverged). Every chunk swapped in is decoded after as many control steps as from the
    recorded order."""
    from causeway_ros.bag.reader import iter_messages, resolve_files

    bag, _env, bundle = session
    files = resolve_files(bag)
    arm = [m.log_time_ns for m in iter_messages(files, [ARM])]
    moved = {("/causeway/status", t_swap): max(t for t in arm if t < t_swap) - 10_000_000
             for t_swap, _ in _swaps(files)[1:]}
    recorded, recorded_decodes = _decodes(monkeypatch, bag, bundle)
    early, early_decodes = _decodes(monkeypatch, _retimed(bag, tmp_path / "early_swaps", moved), bundle)
    assert recorded.passed and early.passed, early.summary()
    ch = early.chunks
    # Most moved swaps are settled one way or the other (counted); the decisive checks are that the
    # re-decode passes and every chunk is decoded after as many steps as in the recorded order. On
    # a loaded CPU one moved status of six was counted by neither (stop 33's clean clone) while the
    # re-decode still matched all 48 commands, so the count is bounded below, not equated.
    assert len(moved) >= 4 and ch["swaps_settled_by_commands"] + ch["swaps_after_the_tick_that_asked"] >= 4, \
        early.summary()
    assert early_decodes == recorded_decodes


@slow
def test_redecode_skips_a_tick_the_nodes_timer_did_not_run(session, tmp_path):
    """An rclpy timer delayed past its next period (a starved executor) skips that tick: no
    command, no schedule step, the chunk's next action one tick later. Made here from the
    recording: the slot of the second command after a swap is left silent, and that command and
    every later one of its chunk come one tick later (the last one before the next swap is never
    sent). The silent slot is not a tick of the re-decode, so its commands stay the recorded ones."""
    from causeway_ros.bag.reader import iter_messages, resolve_files
    from causeway_ros.bag.redecode import RedecodeConfig, redecode

    bag, _env, bundle = session
    files = resolve_files(bag)
    swaps = [t for t, _ in _swaps(files)]
    grip = [m.log_time_ns for m in iter_messages(files, [GRIPPER])]
    chunk = [m.log_time_ns for m in iter_messages(files, [ARM]) if swaps[1] < m.log_time_ns < swaps[2]]
    assert len(chunk) >= 5, chunk
    retime: dict[tuple[str, int], int | None] = {}
    for topic, times in ((ARM, chunk), (GRIPPER, [min(grip, key=lambda g: abs(g - t)) for t in chunk])):
        retime[(topic, times[-1])] = None  # the action the node had no tick left for
        for earlier, later in zip(times[1:-1], times[2:]):
            retime[(topic, earlier)] = later
    skipped = _retimed(bag, tmp_path / "timer_skip", retime)
    report = redecode(skipped, RedecodeConfig(policy=bundle, tolerance_rad=SAME_RAD, gripper_tolerance=SAME_RAD))
    assert report.passed, report.summary()
    assert report.chunks["ticks_the_node_skipped"] >= 1 and report.commands["redecoded_only"] == 0, report.summary()


@slow
def test_redecode_keeps_the_nodes_verdict_where_the_recorder_lagged(session, tmp_path):
    """A recorder starved of CPU logs sensor messages late or drops them, so at a tick or decode
    the node found fresh the bag's newest frames can look stale. The recorded command (or the
    status of the chunk) shows the node had fresh inputs: the re-decode uses the bag's newest and
    counts the gap, rather than holding where the node did not. Here the camera frames of the
    ~0.75 s before the second recorded chunk's decode are cut from the bag (the frames are
    constant, so the older ones decode the same chunk)."""
    from causeway_ros.bag.reader import resolve_files
    from causeway_ros.bag.redecode import RedecodeConfig, redecode

    bag, _env, bundle = session
    t_swap, msg = _swaps(resolve_files(bag))[1]
    decode_start = t_swap - msg.decode_latency * 1e9
    cut = _without(bag, tmp_path / "frame_gap", ("/camera/front/image_raw", "/camera/wrist/image_raw"),
                   from_ns=decode_start - 0.75e9, before_ns=decode_start + 0.02e9)
    report = redecode(cut, RedecodeConfig(policy=bundle, tolerance_rad=SAME_RAD, gripper_tolerance=SAME_RAD))
    assert report.passed, report.summary()
    assert report.input_gaps >= 1 and report.chunks["plan_errors"] == 0, report.summary()


@slow
def test_redecode_cli_json_exit_codes_and_bad_input(session, tmp_path, capsys):
    """``causeway replay BAG --policy CKPT``: 0 within tolerance, 1 beyond, 2 on bad input."""
    from causeway_ros.bag_cli import main_replay

    bag, _env, bundle = session
    assert main_replay([str(bag), "--policy", str(bundle), "--json", "--tolerance", "1e-6"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and report["joint_error_rad"]["max"] <= 1e-6
    assert main_replay([str(bag), "--policy", str(bundle), "--noise-seed", "1"]) == 1  # other decoding noise
    assert "commands diverge by more than 0.001 rad" in capsys.readouterr().out

    broken = tmp_path / "broken"
    shutil.copytree(bundle, broken)
    (broken / "model.safetensors").write_bytes(b"not a checkpoint")
    assert main_replay([str(bag), "--policy", str(broken)]) == 2
    assert "cannot load policy bundle" in capsys.readouterr().err

    # The recorder subscribed to the status late (the node's echo of the instruction and its first
    # chunks' statuses are missing): a bad-input error, not a divergence of the policy. The cut is
    # after the fifth MOTION command: holds can come first (CI once had one a second before the
    # first move, and a cut one second after it left a bag that replays correctly).
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    from causeway_ros.bag.reader import iter_messages, resolve_files

    motion = [m.log_time_ns for m in iter_messages(resolve_files(bag), [ARM])
              if deserialize_message(m.data, JointTrajectory).points]
    late = _without(bag, tmp_path / "late_status", ("/causeway/status",), before_ns=motion[4] + 1)
    assert main_replay([str(late), "--policy", str(bundle)]) == 2
    assert "the recorder missed the policy node's status when it took the instruction" in capsys.readouterr().err

    truncated = tmp_path / "truncated"
    shutil.copytree(bag, truncated)
    (f,) = sorted(truncated.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    assert main_replay([str(truncated), "--policy", str(bundle)]) == 2
    assert "causeway bag repair" in capsys.readouterr().err


def test_redecode_names_the_missing_topics(tmp_path, dev_bundle):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from causeway_ros.bag.redecode import RedecodeConfig, RedecodeError, redecode
    from causeway_ros.bag.writer import BagWriter, TopicInfo

    writer = BagWriter(tmp_path / "bag")  # a bag of one instruction: nothing to re-decode
    writer.add_topic(TopicInfo("/causeway/instruction", "std_msgs/msg/String", []))
    writer.write("/causeway/instruction", serialize_message(String(data=INSTRUCTION)), 1_000_000_000)
    writer.close()
    with pytest.raises(RedecodeError, match=r"lacks \['/joint_states', '/camera/front/image_raw', "
                                            r"'/camera/wrist/image_raw', '/xarm6_traj_controller/joint_trajectory'\]"):
        redecode(tmp_path / "bag", RedecodeConfig(policy=dev_bundle))


class _Probe:
    """The fresh node's commands and status, by wall time of arrival, in this process."""

    def __init__(self):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from trajectory_msgs.msg import JointTrajectory

        from causeway_msgs.msg import Status

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("replay_probe", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.arm: list[tuple[float, object]] = []
        self.status: list[tuple[float, object]] = []
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointTrajectory, ARM, lambda m: self.arm.append((time.monotonic(), m)), qos)
        self.node.create_subscription(Status, "/causeway/status", lambda m: self.status.append((time.monotonic(), m)), qos)

    def spin_while(self, proc: subprocess.Popen, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _align(fresh: list[np.ndarray], recorded: list[np.ndarray]) -> list[int | None]:
    """For each fresh command, the index of the recorded command it equals (to SAME_RAD) in a
    longest in-order pairing of the two streams (a longest common subsequence); None if unpaired."""
    same = np.array([[float(np.abs(r - q).max()) <= SAME_RAD for r in recorded] for q in fresh], dtype=bool)
    n, m = same.shape
    length = np.zeros((n + 1, m + 1), dtype=int)
    for i in range(n - 1, -1, -1):
        for j in range(m - 1, -1, -1):
            length[i, j] = length[i + 1, j + 1] + 1 if same[i, j] else max(length[i + 1, j], length[i, j + 1])
    out, i, j = [], 0, 0
    while i < n:
        if j < m and same[i, j] and length[i, j] == length[i + 1, j + 1] + 1:
            out.append(j)
            i, j = i + 1, j + 1
        elif j < m and length[i, j + 1] >= length[i + 1, j]:
            j += 1
        else:
            out.append(None)
            i += 1
    return out


@slow
def test_replay_into_a_fresh_node_reproduces_the_recorded_commands(session, tmp_path, monkeypatch):
    """Tolerance: a command is reproduced when it equals (to SAME_RAD) a recorded command, in the
    recorded order. Decode timing a replay cannot fix (a decode ending just before or after a tick
    boundary) makes the node skip other actions of a new chunk than the recording did, from none
    to one more than the recording's largest skip (``skipped_actions``; 1-4 with decodes of
    0.1-0.4 s); so per chunk of N_ACTIONS that many fresh commands may be ones the recording never
    executed, or recorded ones passed over (at least 2), and the shifts add up over the run (the
    fresh stream is compared by order, not by tick)."""
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import JointTrajectory

    from causeway_msgs.msg import Status
    from causeway_ros.bag.reader import iter_messages, resolve_files

    bag, env, bundle = session
    files = resolve_files(bag)
    recorded = [(m.log_time_ns * 1e-9, np.array(msg.points[-1].positions))
                for m in iter_messages(files, [ARM])
                if (msg := deserialize_message(m.data, JointTrajectory)).points and not _is_hold(msg)]
    most_skipped = max(deserialize_message(m.data, Status).skipped_actions
                       for m in iter_messages(files, ["/causeway/status"]))
    # On the bag's clock (replay --clock): the recorded joint states are stamped when they were
    # measured, and a node on the wall clock rightly holds on them as stale.
    node = _start_node(bundle, env, tmp_path / "fresh_node.log", "-p", "use_sim_time:=true")
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_HOME", "ROS_LOG_DIR"):
        monkeypatch.setenv(key, env[key])
    probe = _Probe()
    try:
        replay = subprocess.Popen([sys.executable, "-m", "causeway_ros.bag_cli", "replay", str(bag), "--topics", *INPUTS,
                                   "--live", "--clock", "100", "--wait-for-subscribers", "120",
                                   "--discovery-wait", "1.0"],
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        probe.spin_while(replay, timeout=240)
        out = replay.communicate(timeout=30)[0]
    finally:
        probe.close()
        _stop(node)
    assert replay.returncode == 0 and "replayed" in out, out
    fresh = [q for _, q in _moves(probe.arm)]
    log = (tmp_path / "fresh_node.log").read_text()
    assert len(fresh) >= len(recorded) - 3, (log, len(fresh), len(recorded))
    rec = [q for _, q in recorded]
    matches = _align(fresh, rec)
    done = next((i for i, j in enumerate(matches) if j == len(rec) - 1), len(fresh) - 1) + 1
    compared = matches[:done]  # after the recorded stream ended the replay's inputs went stale: the node held
    missed = [i for i, j in enumerate(compared) if j is None]
    matched = [j for j in compared if j is not None]
    chunks, per_chunk = -(-len(rec) // N_ACTIONS), max(2, most_skipped + 1)
    assert len(matched) >= len(rec) - per_chunk * chunks, (matches, most_skipped, log)
    assert len(missed) <= per_chunk * chunks, (matches, most_skipped, log)
    print(f"fresh node: {len(compared)} commands compared, {len(matched)} equal to recorded ones in order "
          f"({sum(j == i for i, j in enumerate(compared))} at the same position), {len(missed)} never recorded, "
          f"{len(rec) - len(matched)} recorded ones not sent")
