"""Where a head's from-scratch corn trials fail: the TCP's yaw against the cob's axis, per step.

    python bench/corn_grasp_trace.py --bundle checkpoints/sim/diffusion --label mix360-diffusion \
        --out /tmp/corn_trace.json

Replays the sweep's own from-scratch corn trials (``causeway eval scratch``: the same trial seeds,
initial states 0..7 × rollouts 0..2, eval.yaml's horizon and the bundle's actions per chunk) and
records, at every step, the closure command, the TCP height above the cob's centre (m), the
gripper closure, whether both pads touch the cob, the TCP position in the cob's frame (m; x along
the cob's axis) and the yaw error: the angle from the TCP's x axis to the cob's axis, wrapped to
(−90°, 90°] because the parallel gripper is symmetric under a half turn (0 = fingers across the
cob). Prints, per trial, the yaw error at the start and one step before the first close command
(or at step 50), and the outcome; the JSON keeps the traces.

The layout lays the cob along world y (±0.3 rad) and the TCP starts along world x, so the
starting yaw error sits near ±90°, where the expert's default rule (turn to the nearer of the two
yaws across the cob) turns one way or the other in look-alike scenes.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys

import numpy as np


def yaw_error_deg(cob_quat_xyzw, ee_rotation) -> float:
    from scipy.spatial.transform import Rotation

    from sim_bridge.expert import _wrap_half_pi, tcp_yaw

    R_cob = Rotation.from_quat(np.asarray(cob_quat_xyzw)).as_matrix()
    return math.degrees(_wrap_half_pi(math.atan2(R_cob[1, 0], R_cob[0, 0]) - tcp_yaw(np.asarray(ee_rotation))))


def trace_trial(ctx, init_index: int, rollout: int, label: str) -> dict:
    from scipy.spatial.transform import Rotation

    from causeway_core.eval import rollout as R
    from causeway_core.eval.trials import TrialSpec

    spec = TrialSpec(kind="scratch", policy=label, method="bare", source=None, target="corn",
                     timing="scratch", init_index=init_index, rollout=rollout)
    driver = R.start_bare(spec, ctx, "corn")
    grasp = R.GraspMonitor(ctx, "corn")
    steps = []
    for step in range(ctx.config.protocol.target_horizon):
        wobs, _ = driver.step()
        command = float(driver.last_action[6])
        grasp.update(wobs, command, step)
        p_cob, q_cob = (np.asarray(x) for x in wobs["objects"]["corn"])
        in_cob = Rotation.from_quat(q_cob).as_matrix().T @ (np.asarray(wobs["ee_position"]) - p_cob)
        steps.append({"closure_command": round(command, 3),
                      "tcp_height_m": round(float(wobs["ee_position"][2] - p_cob[2]), 4),
                      "gripper": round(float(wobs["gripper"]), 3), "pads_on_cob": wobs["held"] == "corn",
                      "tcp_in_cob_m": [round(float(v), 4) for v in in_cob],
                      "yaw_error_deg": round(yaw_error_deg(q_cob, wobs["ee_rotation"]), 1)})
        if ctx.world.success("corn"):
            break
    close = next((i for i, s in enumerate(steps) if s["closure_command"] > 0.5), None)
    before = steps[(close - 1) if close else min(50, len(steps) - 1)]
    return {"init_index": init_index, "rollout": rollout, "success": bool(ctx.world.success("corn")),
            "first_close_step": close, "yaw_error_start_deg": steps[0]["yaw_error_deg"],
            "yaw_error_before_close_deg": before["yaw_error_deg"],
            "tcp_height_before_close_m": before["tcp_height_m"], **grasp.summary(), "steps": steps}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bundle", required=True)
    p.add_argument("--label", required=True, help="the sweep label whose trial seeds to replay")
    p.add_argument("--out", required=True, help="JSON with every trial's trace")
    p.add_argument("--initial-states", default="0,1,2,3,4,5,6,7")
    p.add_argument("--rollouts", type=int, default=3)
    args = p.parse_args(argv)

    from causeway_core.eval.config import load_eval_config
    from causeway_core.eval.context import ContextSpec, get_context

    ctx = get_context(ContextSpec(bundle=args.bundle, label=args.label, config=load_eval_config()))
    trials = []
    for k in (int(x) for x in args.initial_states.split(",")):
        for r in range(args.rollouts):
            t = trace_trial(ctx, k, r, args.label)
            trials.append(t)
            print(f"init {k} rollout {r}: {'success' if t['success'] else 'FAIL   '} yaw error "
                  f"{t['yaw_error_start_deg']:6.1f} deg at the start, {t['yaw_error_before_close_deg']:6.1f} "
                  f"before the close (step {t['first_close_step']}), TCP {1e3 * t['tcp_height_before_close_m']:5.1f} "
                  f"mm above the cob's centre", flush=True)
    for ok in (True, False):
        errs = [abs(t["yaw_error_before_close_deg"]) for t in trials if t["success"] == ok]
        if errs:
            print(f"{'successes' if ok else 'failures '}: {len(errs)}, |yaw error| before the close median "
                  f"{statistics.median(errs):.1f} deg (max {max(errs):.1f})")
    with open(args.out, "w") as f:
        json.dump({"bundle": args.bundle, "label": args.label, "trials": trials}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
