"""``make demo`` / ``causeway demo``: one instruction switch in the headless sim, Causeway off then on.

For each method (``bare``, ``causeway``) the whole stack starts as separate processes (sim_node,
policy_node, recorder — what ``causeway bringup --sim`` starts), the robot begins the first task,
and ``switch_step`` policy steps after it started moving the instruction changes. The demo then
watches the sim's success predicate for the new task and the policy node's status (phase trace,
entry into the handoff neighbourhood) until success or ``timeout_s``; it prints one table and
where each run's files are (``runs/<timestamp>-demo-<method>/``: logs, MCAP bag, summary.json).

Settings: hardware_config/config/demo.yaml (policy bundle, scene, instructions, timing).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from causeway_core.paths import REPO_ROOT, config_file
from causeway_ros.bringup import StackSpec, new_run_dir, write_summary
from causeway_ros.processes import stop_all


@dataclass
class DemoConfig:
    policy: str
    scene_task: str
    init_index: int
    seed: int
    first_instruction: str
    switch_step: int
    second_instruction: str
    timeout_s: float
    methods: list[str]
    real_time_factor: float = 1.0
    objects: str = "ground_truth"  # source of /causeway/objects (bringup's --objects: ground_truth, scene, tags)

    @classmethod
    def load(cls, path: Path) -> "DemoConfig":
        data = yaml.safe_load(path.read_text())
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"{path}: unknown keys {unknown}")
        return cls(**data)


@dataclass
class DemoOutcome:
    method: str
    success: bool
    switched_at_s: float | None
    success_after_s: float | None
    reentry_after_s: float | None
    phases: list[tuple[float, str]] = field(default_factory=list)
    run_dir: Path | None = None
    note: str = ""


class _Watcher:
    """Collects /sim/task_status and /causeway/status in the demo process (sim-time stamps)."""

    def __init__(self):
        import rclpy
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from causeway_msgs.msg import Status
        from causeway_ros.policy_node import COMMAND_QOS, INSTRUCTION_QOS

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("causeway_demo", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.sim: dict | None = None
        self.statuses: list = []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, "/sim/task_status", self._on_sim, latched)
        self.node.create_subscription(Status, "/causeway/status", self.statuses.append, COMMAND_QOS)
        self.instruction_pub = self.node.create_publisher(String, "/causeway/instruction", INSTRUCTION_QOS)

    def _on_sim(self, msg):
        self.sim = json.loads(msg.data)

    def spin_until(self, predicate, wall_timeout: float) -> bool:
        t_end = time.monotonic() + wall_timeout
        while time.monotonic() < t_end:
            self.executor.spin_once(timeout_sec=0.05)
            if predicate():
                return True
        return False

    def instruct(self, text: str) -> None:
        from std_msgs.msg import String

        self.instruction_pub.publish(String(data=text))

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def run_one(cfg: DemoConfig, method: str, policy: Path, log) -> DemoOutcome:
    run_dir = new_run_dir(f"demo-{method}")
    spec = StackSpec(policy=policy, run_dir=run_dir, sim=True, method=method, task=cfg.scene_task,
                     init_index=cfg.init_index, seed=cfg.seed, instruction=cfg.first_instruction,
                     real_time_factor=cfg.real_time_factor, objects=cfg.objects)
    nodes = [n.start() for n in spec.nodes()]
    watcher = _Watcher()
    outcome = DemoOutcome(method, False, None, None, None, run_dir=run_dir)
    try:
        def dead():
            return [n.name for n in nodes if not n.alive()]

        # The policy node is ready once it has decoded its first chunk.
        ok = watcher.spin_until(lambda: dead() or any(s.chunk_index >= 1 for s in watcher.statuses), 300)
        if not ok or dead():
            outcome.note = f"stack did not come up ({dead() or 'no chunk within 300 s'}); see {run_dir}/logs"
            return outcome
        t_start = watcher.sim["t"]
        log(f"  [{method}] '{cfg.first_instruction}' running (sim t={t_start:.1f} s)")
        t_switch = t_start + cfg.switch_step * 0.1
        watcher.spin_until(lambda: dead() or watcher.sim["t"] >= t_switch, 600)
        target = _task_of(cfg.second_instruction)
        watcher.instruct(cfg.second_instruction)
        outcome.switched_at_s = watcher.sim["t"]
        n_before = len(watcher.statuses)
        log(f"  [{method}] switch to '{cfg.second_instruction}' at sim t={outcome.switched_at_s:.1f} s")
        t_end = outcome.switched_at_s + cfg.timeout_s
        watcher.spin_until(lambda: dead() or watcher.sim["success"][target] or watcher.sim["t"] >= t_end, 1800)
        outcome.success = bool(watcher.sim["success"][target])
        if outcome.success:
            outcome.success_after_s = watcher.sim["t"] - outcome.switched_at_s
        last = None
        for s in watcher.statuses[n_before:]:
            if s.instruction != cfg.second_instruction[:256]:
                continue
            t = s.stamp.sec + 1e-9 * s.stamp.nanosec - outcome.switched_at_s
            if s.phase != last:
                outcome.phases.append((round(t, 1), s.phase))
                last = s.phase
            if outcome.reentry_after_s is None and (s.in_entry_basin or s.phase in ("DWELL", "HANDOFF")):
                outcome.reentry_after_s = max(0.0, t)
        if dead():
            outcome.note = f"{dead()} exited; see {run_dir}/logs"
        return outcome
    finally:
        watcher.close()
        stop_all(nodes)
        write_summary(run_dir, spec, {
            "demo": True, "first_instruction": cfg.first_instruction, "second_instruction": cfg.second_instruction,
            "switch_step": cfg.switch_step, "success": outcome.success, "switched_at_s": outcome.switched_at_s,
            "success_after_s": outcome.success_after_s, "reentry_after_s": outcome.reentry_after_s,
            "phases": outcome.phases, "note": outcome.note,
        })


def _task_of(instruction: str) -> str:
    from causeway_core.tasks import load_task_library

    task = load_task_library().match(instruction)
    if task is None:
        raise ValueError(f"demo instruction {instruction!r} is not in the task library")
    return task.name


def table(outcomes: list[DemoOutcome]) -> str:
    fmt = lambda v: "-" if v is None else f"{v:.1f} s"  # noqa: E731
    rows = ["| method | success | first in S_B(g) or T* neighbourhood | success after switch | phase trace |",
            "|---|---|---|---|---|"]
    for o in outcomes:
        trace = " → ".join(f"{p}@{t:g}s" for t, p in o.phases) or "-"
        rows.append(f"| {o.method} | {'yes' if o.success else 'no'} | {fmt(o.reentry_after_s)} | "
                    f"{fmt(o.success_after_s)} | {trace} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="causeway demo", description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=None, help="demo YAML (default hardware_config/config/demo.yaml)")
    parser.add_argument("--policy", type=Path, default=None, help="override the config's policy bundle")
    args = parser.parse_args(argv)
    cfg = DemoConfig.load(args.config or config_file("demo.yaml"))
    policy = (args.policy or (REPO_ROOT / cfg.policy)).resolve()
    if not (policy / "config.json").is_file():
        print(f"causeway demo: no policy bundle at {policy}")
        return 1
    os.environ.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 40))
    print(f"causeway demo: {cfg.scene_task} scene #{cfg.init_index}, '{cfg.first_instruction}' → "
          f"'{cfg.second_instruction}' at step {cfg.switch_step}; policy {policy.relative_to(REPO_ROOT) if policy.is_relative_to(REPO_ROOT) else policy}")
    outcomes = [run_one(cfg, m, policy, lambda s: print(s, flush=True)) for m in cfg.methods]
    print()
    print(table(outcomes))
    print()
    for o in outcomes:
        print(f"{o.method}: {o.run_dir}" + (f"  ({o.note})" if o.note else ""))
    return 0 if all(not o.note for o in outcomes) else 1
