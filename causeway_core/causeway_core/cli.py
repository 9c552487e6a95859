"""The ``causeway`` command line: one entry point, one verb per user task.

Each verb lives in the module that owns the capability and exposes ``main(argv) -> int``; this
file only dispatches, so ``causeway --help`` stays fast and works without torch, MuJoCo or ROS.
Verbs that need the ROS stack or the simulator say which environment to source when their
module cannot be imported.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class Verb:
    name: str
    target: str  # "package.module:function", called with the remaining argv
    summary: str
    needs: str  # what must be installed / sourced, shown when the import fails


VERBS: tuple[Verb, ...] = (
    Verb("doctor", "causeway_core.doctor:main", "check this machine can run the stack", "the venv"),
    Verb("collect", "sim_bridge.collect:main", "record scripted-expert demos (LeRobotDataset v3)",
         "sim_bridge (source scripts/env.sh)"),
    Verb("train", "causeway_core.policies.train:main", "train a small sim policy head",
         "torch + lerobot"),
    Verb("average", "causeway_core.policies.average:main",
         "average fine-tuned checkpoints' weights (a model soup)", "torch + safetensors"),
    Verb("bundle", "causeway_core.bundle:main", "add T*/S_B(g) + gains to a checkpoint (a policy bundle)",
         "the venv"),
    Verb("demo", "causeway_ros.demo:main", "one instruction switch in the headless sim, off vs on",
         "causeway_ros + sim_bridge (source scripts/env.sh)"),
    Verb("bench", "causeway_core.bench_cli:main", "benchmarks (latency, sim speed)", "torch"),
    Verb("eval", "causeway_core.eval.cli:main", "the paper's switch protocol in the sim",
         "sim_bridge + torch"),
    Verb("report", "causeway_core.eval.report:main", "tables and plots from a results file",
         "the venv"),
    Verb("instruct", "causeway_ros.cli:instruct", "publish one instruction, confirm receipt",
         "causeway_ros (source scripts/env.sh)"),
    Verb("bringup", "causeway_ros.cli:bringup", "start sim_node/policy_node/recorder",
         "causeway_ros (source scripts/env.sh)"),
    Verb("arm", "causeway_ros.cli:arm", "enable/disable the xArm driver's motion (the operator's step after a fault)",
         "causeway_ros (source scripts/env.sh)"),
    Verb("replay", "causeway_ros.bag_cli:main_replay", "republish a bag, or re-decode it offline",
         "causeway_ros (source scripts/env.sh)"),
    Verb("view", "causeway_ros.bag_cli:main_view", "write a Rerun recording of a bag", "rerun-sdk"),
    Verb("bag", "causeway_ros.bag_cli:main_bag", "bag utilities (repair, info, to-lerobot)", "mcap"),
    Verb("scene", "causeway_ros.scene_cli:main", "the cell's object poses: teach one with the TCP, check the file",
         "causeway_ros (source scripts/env.sh)"),
    Verb("calibrate", "causeway_ros.calibrate_cli:main", "camera poses from the reference AprilTags (extrinsics, hand-eye)",
         "causeway_ros (source scripts/env.sh)"),
)


def _resolve(verb: Verb):
    module_name, func_name = verb.target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise SystemExit(
            f"causeway {verb.name}: cannot import {module_name} ({exc}); it needs {verb.needs}."
        ) from exc
    return getattr(module, func_name)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="causeway",
        description="Causeway: restore task accessibility after instruction switches (xArm 6).",
    )
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for verb in VERBS:
        sub.add_parser(verb.name, help=verb.summary, add_help=False)
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    by_name = {v.name: v for v in VERBS}
    if argv[0] not in by_name:
        parser.error(f"unknown verb {argv[0]!r}; choose from {', '.join(by_name)}")
    func = _resolve(by_name[argv[0]])
    return int(func(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
