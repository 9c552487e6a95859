"""Calibrate a head's write gains (hardware_config/config/gains.yaml) from measured responses.

For switch states s (the scripted expert's state at step 30 and 60 of every task A) and every
other task B, the write engine's channel directions toward B's targets (p0 / R* of the schedule's
first decision) are computed at δ = 0 and the chunk is decoded with δ = α ĝ^c for a ladder of α.
The response is the change of the channel objective J^c on the chunk sum (Eq. 8-14). The gain of
a channel is the smallest α on the ladder whose median response reaches the target change:

    position: +0.10 m of chunk-sum translation toward the target (≈ 6 mm per action over H = 16)
    approach: +0.30 rad of chunk-sum rotation toward R*'s approach axis
    roll:     +0.30 rad (then tapered by Eq. 15 at run time)
    gripper:  +4.0 of chunk-sum opening (a quarter of a chunk fully opened)

One profile per head, fixed across pairs and timings (paper Sec. V-A). Prints YAML to paste.

    python bench/calibrate_gains.py --bundle checkpoints/sim/flow
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

TARGETS = {"position": 0.10, "approach": 0.30, "roll": 0.30, "gripper": 4.0}
LADDER = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


def main(argv=None) -> int:
    import torch

    from causeway_core.bundle import load_bundle
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.eval.demos import expert_demonstration
    from causeway_core.eval.rollout import robot_observation
    from causeway_core.geometry import channel_directions
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.observation import policy_inputs
    from causeway_core.schedule import EngagementSchedule
    from causeway_core.tasks import load_task_library
    from causeway_core.write.engine import WriteEngine
    from causeway_core.write.objectives import channel_objectives
    from sim_bridge.expert import ScriptedExpert
    from sim_bridge.world import SimWorld

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bundle", type=Path, required=True)
    p.add_argument("--inits", type=int, default=2)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    library, basin_cfg, sched_cfg = load_task_library(), load_basin_config(), load_schedule_config()
    bundle = load_bundle(args.bundle, library, basin_cfg)
    engine = WriteEngine(bundle.policy)
    kin = XArm6Kinematics()
    world = SimWorld(render=True)
    responses: dict[str, dict[float, list[float]]] = {c: {a: [] for a in LADDER} for c in TARGETS}
    for task_a in library:
        for k in range(args.inits):
            world.reset(task_a, k, seed=0)
            expert = ScriptedExpert()
            expert.reset(task_a)
            for step in range(61):
                if step in (30, 60):
                    obs = robot_observation(world.observe(render=True))
                    p_ee, R = kin.fk(obs.joint_positions)
                    for task_b in library:
                        if task_b == task_a:
                            continue
                        entry = bundle.reentry[task_b]
                        sched = EngagementSchedule(library[task_b], entry.targets, bundle.gains, sched_cfg, None)
                        g = _gripper(obs, basin_cfg, kin)
                        d = sched.step(p_ee, R, g, obs.object_positions)
                        if not d.write_active:
                            continue
                        target = d.position_target if d.position_target is not None else p_ee
                        cd = channel_directions(target, d.orientation_target, p_ee, R)
                        dirs = {"position": cd.u_p, "approach": cd.u_perp, "roll": cd.u_roll}
                        channels = tuple(c for c in d.gains)  # gripper alone in release, else the return channels
                        inputs = policy_inputs(obs)
                        ctx = bundle.policy.prepare(inputs, library[task_b].instruction)
                        try:
                            units, values, _norms, bare, _ = engine.channel_gradients(ctx, channels, dirs)
                        except FloatingPointError:
                            continue
                        for c in channels:
                            j0 = float(channel_objectives(bare, (c,), dirs)[0])
                            for a in LADDER:
                                chunk = engine.decode_with_delta(ctx, a * units[c])
                                responses[c][a].append(float(channel_objectives(chunk, (c,), dirs)[0]) - j0)
                world.step(expert.act(world), render=False)
    gains, table = {}, {}
    for c, by_alpha in responses.items():
        med = {a: (statistics.median(v) if v else None) for a, v in by_alpha.items()}
        table[c] = {str(a): m for a, m in med.items()}
        reach = [a for a in LADDER if med[a] is not None and med[a] >= TARGETS[c]]
        gains[c] = reach[0] if reach else LADDER[-1]
    profile = {"position": gains["position"], "approach": gains["approach"], "roll_max": gains["roll"],
               "gripper": gains["gripper"]}
    report = {"bundle": str(args.bundle), "targets": TARGETS, "median_response": table, "profile": profile,
              "n": {c: len(v[LADDER[0]]) for c, v in responses.items()}}
    print(json.dumps(report, indent=2))
    if args.out:
        args.out.write_text(json.dumps(report, indent=2))
    return 0


def _gripper(obs, basin_cfg, kin):
    from causeway_core.state import gripper_state

    p, _ = kin.fk(obs.joint_positions)
    cmd = 1.0 if obs.gripper_closure > basin_cfg.gripper.open_max_closure else 0.0
    return gripper_state(obs.gripper_closure, cmd, basin_cfg.gripper, previous_closure=obs.gripper_closure,
                         tcp_position=p, object_positions=obs.object_positions)


if __name__ == "__main__":
    raise SystemExit(main())
