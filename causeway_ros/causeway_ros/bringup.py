"""``causeway bringup``: start the stack as separate processes (what the launch files start).

    causeway bringup --sim [--policy checkpoints/sim/flow] [--task plate --init-index 0 --seed 0]
                     [--method causeway|bare] [--no-record] [--instruction "..."] [--duration S]

``--policy`` defaults to the committed sim head ``checkpoints/sim/flow`` with ``--sim``; it is
required without (the robot runs a bundle made for it). Without ``--instruction`` the policy node
waits for ``/causeway/instruction``.

Processes: ``sim_bridge sim_node`` (with --sim), ``causeway_ros policy_node``, ``causeway_ros
recorder`` (unless --no-record), ``causeway_ros scene_publisher`` (``--objects scene``: the default on
the robot, as robot.launch.py; in the sim it replaces sim_node's ground truth, as sim.launch.py
``objects:=scene``) or ``causeway_ros tag_localizer`` (``--objects tags``, with ``--tag-camera``'s
stream; in the sim on sim_node's localization stream of that camera), each with the parameters
the launch files pass. Logs and the MCAP bag go to ``runs/<timestamp>-<name>/``; Ctrl-C stops
everything cleanly (SIGINT first, so the bag is finalised) and writes ``summary.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from causeway_core.paths import REPO_ROOT, config_file, runs_dir
from causeway_ros.processes import NodeProcess, node, stop_all, wait_alive

SIM_POLICY = REPO_ROOT / "checkpoints" / "sim" / "flow"  # the committed sim head: --sim without --policy
OBJECT_SOURCES = ("ground_truth", "scene", "tags", "none")
TAG_CAMERAS = ("front", "wrist")
# sim_node's /camera/<camera>_hd for tag_localizer, at the size camera_calibration.yaml calibrates
SIM_TAG_STREAM_SIZE = {"front": 1600, "wrist": 800}


def new_run_dir(name: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = runs_dir() / f"{stamp}-{name}"
    suffix = 1
    while path.exists():
        suffix += 1
        path = runs_dir() / f"{stamp}-{name}-{suffix}"
    path.mkdir(parents=True)
    return path


def git_revision() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True,
                              timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@dataclass
class StackSpec:
    """What to start; one place for the parameters both bringup and the demo pass."""

    policy: Path
    run_dir: Path
    sim: bool = True
    method: str = "causeway"
    task: str = "plate"
    init_index: int = 0
    seed: int = 0
    device: str = "cpu"
    record: bool = True
    instruction: str = ""
    real_time_factor: float = 1.0  # sim seconds per wall second (sim only; see sim_node)
    extra_policy_params: dict = field(default_factory=dict)
    objects: str = ""  # source of /causeway/objects: ground_truth (sim), scene (scene_publisher), tags
    #                    (tag_localizer), none; "" = the mode's
    scene_file: Path | None = None  # scene_publisher's file (None: hardware_config/config/scene.yaml)
    tag_camera: str = "front"  # the camera tag_localizer localizes with (objects tags)

    def objects_source(self) -> str:
        source = self.objects or ("ground_truth" if self.sim else "scene")
        if source not in OBJECT_SOURCES or (source == "ground_truth" and not self.sim):
            raise ValueError(f"objects {source!r}: choose from {['scene', 'tags', 'none'] + (['ground_truth'] if self.sim else [])}")
        return source

    def nodes(self, env: dict[str, str] | None = None) -> list[NodeProcess]:
        env = dict(env or os.environ)
        logs = self.run_dir / "logs"
        out: list[NodeProcess] = []
        objects = self.objects_source()
        if self.sim:
            out.append(node("sim_bridge", "sim_node",
                            {"task": self.task, "init_index": self.init_index, "seed": self.seed,
                             "real_time_factor": self.real_time_factor,
                             **({} if objects == "ground_truth" else {"ground_truth_objects": False}),
                             **({"tag_stream_rate_hz": 2.0, "tag_stream_camera": self.tag_camera,
                                 "tag_stream_size": SIM_TAG_STREAM_SIZE[self.tag_camera]} if objects == "tags" else {})},
                            logs, env))
        if objects == "scene":
            out.append(node("causeway_ros", "scene_publisher",
                            {"scene_file": str(self.scene_file or config_file("scene.yaml")), "use_sim_time": self.sim},
                            logs, env))
        if objects == "tags":
            out.append(node("causeway_ros", "tag_localizer",
                            {"use_sim_time": self.sim, "camera": self.tag_camera,
                             **({"image_topic": f"/camera/{self.tag_camera}_hd/image_raw"} if self.sim else {})},
                            logs, env))
        policy_params = {
            "policy": str(self.policy), "method": self.method, "device": self.device,
            "use_sim_time": self.sim,
            # the sim keeps the islands study's behaviour: unknown text runs the bare policy
            **({"unknown_instruction": "bare"} if self.sim else {}),
            **self.extra_policy_params,
        }
        if self.instruction:  # '-p initial_instruction:=' (empty) is not a value rcl can parse
            policy_params["initial_instruction"] = self.instruction
        out.append(node("causeway_ros", "policy_node", policy_params, logs, env,
                        params_file=config_file("policy_node.yaml")))
        if self.record:
            run_parameters = json.dumps({**policy_params, "task": self.task, "init_index": self.init_index,
                                         "seed": self.seed, "sim": self.sim})
            out.append(node("causeway_ros", "recorder", {"use_sim_time": self.sim}, logs, env, cli_args=[
                "--bag-dir", str(self.run_dir / "bag"), "--policy-checkpoint", str(self.policy),
                "--run-parameters", run_parameters]))
        return out


def write_summary(run_dir: Path, spec: StackSpec, extra: dict) -> Path:
    summary = {
        "policy": str(spec.policy), "method": spec.method, "sim": spec.sim, "task": spec.task,
        "init_index": spec.init_index, "seed": spec.seed, "git_revision": git_revision(), **extra,
    }
    path = run_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=2, default=str))
    return path



def _raise_keyboard_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt

def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="causeway bringup", description=__doc__.splitlines()[0])
    parser.add_argument("--sim", action="store_true", help="start the MuJoCo sim_node too")
    parser.add_argument("--policy", type=Path, default=None,
                        help=f"policy bundle folder (with --sim, default {SIM_POLICY.relative_to(REPO_ROOT)})")
    parser.add_argument("--method", default="causeway", choices=["causeway", "bare"])
    parser.add_argument("--task", default="plate", help="sim scene layout task")
    parser.add_argument("--init-index", type=int, default=0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--no-record", action="store_true")
    parser.add_argument("--instruction", default="", help="initial instruction")
    parser.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: Ctrl-C)")
    parser.add_argument("--name", default="bringup")
    parser.add_argument("--objects", choices=OBJECT_SOURCES, default=None,
                        help="source of /causeway/objects: ground_truth (sim_node's; the --sim default), scene "
                             "(scene_publisher; the robot's default), tags (tag_localizer) or none (another node "
                             "publishes them)")
    parser.add_argument("--tag-camera", choices=TAG_CAMERAS, default="front",
                        help="--objects tags: the camera tag_localizer localizes the objects with")
    parser.add_argument("--scene-file", type=Path, default=None,
                        help="the scene file scene_publisher publishes (default hardware_config/config/scene.yaml)")
    args = parser.parse_args(argv)
    if args.objects == "ground_truth" and not args.sim:
        parser.error("--objects ground_truth needs --sim (the robot has no ground truth)")
    if args.policy is None:
        if not args.sim:
            parser.error("--policy is required without --sim (the sim head is for the sim only)")
        args.policy = SIM_POLICY
    if not args.policy.is_dir():
        parser.error(f"--policy {args.policy}: no such policy bundle folder")
    run_dir = new_run_dir(args.name)
    spec = StackSpec(policy=args.policy.resolve(), run_dir=run_dir, sim=args.sim, method=args.method,
                     task=args.task, init_index=args.init_index, seed=args.seed, device=args.device,
                     record=not args.no_record, instruction=args.instruction, objects=args.objects or "",
                     scene_file=args.scene_file.resolve() if args.scene_file else None, tag_camera=args.tag_camera)
    # Ctrl-C or `kill` stops the stack cleanly, also when bringup was started with SIGINT ignored
    # (a background job of a non-interactive shell, as CI and nohup start it)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _raise_keyboard_interrupt)
    nodes = [n.start() for n in spec.nodes()]
    print(f"causeway bringup: {', '.join(n.name for n in nodes)} started; logs in {run_dir}/logs")
    t0 = time.monotonic()
    dead: list[str] = []
    try:
        while not dead and (args.duration <= 0 or time.monotonic() - t0 < args.duration):
            dead = wait_alive(nodes, 0.5)
    except KeyboardInterrupt:
        pass
    finally:
        stop_all(nodes)
    if dead:
        print(f"causeway bringup: {dead} exited early; see {run_dir}/logs")
    write_summary(run_dir, spec, {"wall_s": time.monotonic() - t0, "exited_early": dead})
    print(f"causeway bringup: run files in {run_dir}")
    return 1 if dead else 0
