"""``causeway bringup``: ``--sim`` without ``--instruction`` or ``--policy`` starts a
stack that stays up — the policy node on the committed sim head, waiting for an instruction
(before, ``-p initial_instruction:=`` killed it: rcl cannot parse an empty value)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from causeway_ros.bringup import SIM_POLICY, StackSpec
from causeway_ros.processes import ros_args


def _policy_argv(spec: StackSpec) -> list[str]:
    (policy,) = [n for n in spec.nodes() if n.name == "policy_node"]
    return policy.argv


def test_empty_instruction_is_left_out_and_a_given_one_passed(tmp_path):
    argv = _policy_argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False))
    assert not any(a.startswith("initial_instruction") for a in argv), argv
    argv = _policy_argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, instruction="press the button"))
    assert "initial_instruction:=press the button" in argv
    with pytest.raises(ValueError, match="empty value"):
        ros_args({"gain_profile": ""})


def test_the_sim_keeps_running_unknown_instructions_bare_the_robot_holds(tmp_path):
    assert "unknown_instruction:=bare" in _policy_argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False))
    robot = _policy_argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, sim=False))
    assert not any(a.startswith("unknown_instruction") for a in robot)  # policy_node.yaml: hold


def _argv(spec: StackSpec) -> dict[str, list[str]]:
    return {n.name: n.argv for n in spec.nodes()}


def test_the_robot_gets_the_scene_publisher_the_sim_its_ground_truth(tmp_path):
    from causeway_core.paths import config_file

    robot = _argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, sim=False))
    assert set(robot) == {"policy_node", "scene_publisher"}  # as robot.launch.py objects:=scene
    assert f"scene_file:={config_file('scene.yaml')}" in robot["scene_publisher"]
    assert "use_sim_time:=false" in robot["scene_publisher"]
    sim = _argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False))
    assert set(sim) == {"sim_node", "policy_node"}
    assert not any(a.startswith("ground_truth_objects") for a in sim["sim_node"])
    scene = _argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, objects="scene",
                            scene_file=tmp_path / "s.yaml"))
    assert "ground_truth_objects:=false" in scene["sim_node"]
    assert f"scene_file:={tmp_path / 's.yaml'}" in scene["scene_publisher"] and "use_sim_time:=true" in scene["scene_publisher"]
    assert set(_argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, sim=False, objects="none"))) == \
        {"policy_node"}
    with pytest.raises(ValueError, match="objects 'ground_truth'"):
        StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, sim=False, objects="ground_truth").nodes()


def test_objects_from_tags_use_the_chosen_cameras_stream(tmp_path):
    """As robot.launch.py / sim.launch.py objects:=tags tag_camera:=...: on the robot the camera's
    own stream (tag_localizer's default topic), in the sim sim_node's stream of that camera at the
    size camera_calibration.yaml calibrates."""
    robot = _argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, sim=False, objects="tags",
                            tag_camera="wrist"))
    assert "camera:=wrist" in robot["tag_localizer"] and not any(a.startswith("image_topic") for a in robot["tag_localizer"])
    for camera, size in (("front", 1600), ("wrist", 800)):
        sim = _argv(StackSpec(policy=SIM_POLICY, run_dir=tmp_path, record=False, objects="tags", tag_camera=camera))
        assert {f"tag_stream_camera:={camera}", f"tag_stream_size:={size}", "ground_truth_objects:=false"} <= \
            set(sim["sim_node"])
        assert {f"camera:={camera}", f"image_topic:=/camera/{camera}_hd/image_raw"} <= set(sim["tag_localizer"])


def test_bringup_needs_a_policy_without_sim(tmp_path, monkeypatch, capsys):
    from causeway_ros.bringup import main

    monkeypatch.setenv("CAUSEWAY_RUNS", str(tmp_path / "runs"))
    with pytest.raises(SystemExit):
        main(["--no-record"])
    assert "--policy is required without --sim" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--no-record", "--policy", str(SIM_POLICY), "--objects", "ground_truth"])
    assert "--objects ground_truth needs --sim" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


@pytest.mark.ros
@pytest.mark.sim
@pytest.mark.models
@pytest.mark.slow
def test_bringup_sim_without_instruction_or_policy_stays_up_and_waits(ros_env, tmp_path):
    import rclpy
    import rclpy.executors

    from causeway_msgs.msg import Status
    from causeway_ros.policy_node import COMMAND_QOS

    runs = tmp_path / "runs"
    # started with SIGINT ignored, as a background job of a non-interactive shell (CI, nohup) starts
    # it: Ctrl-C / SIGINT must still stop the stack cleanly
    proc = subprocess.Popen([sys.executable, "-m", "causeway_core.cli", "bringup", "--sim", "--no-record"],
                            env=dict(ros_env, CAUSEWAY_RUNS=str(runs)), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("bringup_probe", context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    statuses: list = []
    node.create_subscription(Status, "/causeway/status", statuses.append, COMMAND_QOS)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and not statuses and proc.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        t_up = time.monotonic()
        while time.monotonic() - t_up < 3.0 and proc.poll() is None:  # and stays up
            executor.spin_once(timeout_sec=0.1)
        alive = proc.poll() is None
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=60)[0]
    (run,) = sorted(runs.iterdir())
    logs = "\n".join(p.read_text() for p in sorted((run / "logs").glob("*.log")))
    assert statuses and alive, out + logs
    assert statuses[-1].mode == "idle" and statuses[-1].instruction == ""  # waiting for /causeway/instruction
    assert f"loaded {SIM_POLICY.resolve()}" in logs
    summary = json.loads((run / "summary.json").read_text())
    assert summary["exited_early"] == [] and summary["policy"] == str(SIM_POLICY.resolve()), summary
    assert proc.returncode == 0, out
