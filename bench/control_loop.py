"""Control-loop figures of the policy node in the headless sim (DESIGN.md §5: one control step).

Starts sim_node + policy_node (the installed executables, as ``causeway bringup --sim``),
runs the demo's first instruction (the hand starts inside its basin: bare), then switches to the
second (outside the new basin: Causeway engaged until handoff), and measures per mode:

* command rate achieved on /xarm6_traj_controller/joint_trajectory vs the configured rate,
  in sim time (every node runs on /clock);
* decode latency per chunk (wall time) and observation-to-command latency (observation stamp of
  a chunk → its first command), median and p95, from /causeway/status.

    python bench/control_loop.py [--policy checkpoints/sim/flow] [--seconds 40] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from causeway_core.paths import REPO_ROOT, config_file


def pct(values, q):
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def main(argv=None) -> int:
    from causeway_ros.bringup import StackSpec, new_run_dir
    from causeway_ros.demo import DemoConfig, _Watcher
    from causeway_ros.processes import stop_all

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=None)
    parser.add_argument("--seconds", type=float, default=40.0, help="sim seconds after the switch")
    parser.add_argument("--record", action="store_true", help="also run the MCAP recorder")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    cfg = DemoConfig.load(config_file("demo.yaml"))
    policy = (args.policy or REPO_ROOT / cfg.policy).resolve()
    os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 30))
    run_dir = new_run_dir("bench-control-loop")
    spec = StackSpec(policy=policy, run_dir=run_dir, sim=True, method="causeway", task=cfg.scene_task,
                     init_index=cfg.init_index, seed=cfg.seed, record=args.record,
                     instruction=cfg.first_instruction)
    nodes = [n.start() for n in spec.nodes()]
    w = _Watcher()
    commands: list[float] = []  # sim time of each arm command (from the latest /sim/task_status + wall offset)
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import JointTrajectory

    clock = {"t": 0.0}
    w.node.create_subscription(Clock, "/clock", lambda m: clock.__setitem__("t", m.clock.sec + 1e-9 * m.clock.nanosec), 10)
    w.node.create_subscription(JointTrajectory, "/xarm6_traj_controller/joint_trajectory",
                               lambda m: commands.append(clock["t"]) if m.points else None,
                               QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    try:
        assert w.spin_until(lambda: any(s.chunk_index >= 1 for s in w.statuses), 300), "stack did not come up"
        t_a = clock["t"]
        w.spin_until(lambda: clock["t"] >= t_a + cfg.switch_step * 0.1, 600)
        w.instruct(cfg.second_instruction)
        t_switch = clock["t"]
        w.spin_until(lambda: clock["t"] >= t_switch + args.seconds, 1800)
        t_end = clock["t"]
    finally:
        w.close()
        stop_all(nodes)
    per_chunk: dict[int, object] = {}
    for s in w.statuses:
        if s.chunk_index >= 1:
            per_chunk[s.chunk_index] = s  # the latest status of each chunk carries its latencies
    report = {"policy": str(policy), "configured_rate_hz": 10.0}
    modes = {"bare": [], "causeway": []}
    for s in per_chunk.values():
        if s.mode in modes:
            modes[s.mode].append(s)
    for mode, items in modes.items():
        dec = [s.decode_latency for s in items if s.decode_latency > 0]
        o2c = [s.observation_to_command for s in items if s.observation_to_command > 0]
        report[mode] = {
            "chunks": len(items),
            "decode_latency_ms": {"median": 1000 * statistics.median(dec) if dec else None,
                                  "p95": 1000 * pct(dec, 0.95) if dec else None},
            "observation_to_command_ms": {"median": 1000 * statistics.median(o2c) if o2c else None,
                                          "p95": 1000 * pct(o2c, 0.95) if o2c else None},
        }
    before = [t for t in commands if t_a <= t < t_switch]
    after = [t for t in commands if t_switch <= t < t_end]
    report["command_rate_hz_sim"] = {
        "before_switch": len(before) / max(t_switch - t_a, 1e-9),
        "after_switch": len(after) / max(t_end - t_switch, 1e-9),
    }
    print(json.dumps(report, indent=2))
    if args.out:
        args.out.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
