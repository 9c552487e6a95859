"""Simulation speed: physics steps/s, policy steps/s without rendering, rendered frames/s (224x224).

    MUJOCO_GL=egl python bench/sim_speed.py [--steps 100]
Also measures the scripted expert's success per task over 8 initial states x 3 seeds with
--expert. Numbers depend on the machine; nothing here is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--expert", action="store_true")
    p.add_argument("--seeds", default="0,1,2")
    a = p.parse_args()
    import mujoco

    from sim_bridge.world import SimWorld

    out = {}
    w = SimWorld(render=False)
    w.reset("plate", 0, 0)
    n = a.steps * w.substeps
    t = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(w.model, w.data)
    out["physics_steps_per_s"] = n / (time.perf_counter() - t)
    w.reset("plate", 0, 0)
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    for _ in range(a.steps):
        w.step(np.concatenate([rng.uniform(-0.005, 0.005, 3), rng.uniform(-0.02, 0.02, 3), [0.0]]))
    out["policy_steps_per_s_no_render"] = a.steps / (time.perf_counter() - t)
    w.render("front")
    t = time.perf_counter()
    for i in range(a.steps):
        w.render("front" if i % 2 == 0 else "wrist")
    out["rendered_frames_per_s_224"] = a.steps / (time.perf_counter() - t)
    if a.expert:
        from sim_bridge.expert import ScriptedExpert

        seeds = [int(s) for s in a.seeds.split(",")]
        res = {}
        for task in ("button", "plate", "shelf", "corn"):
            ok, grasp, length = 0, [], []
            for i in range(w.layout.n_initial_states):
                for s in seeds:
                    w.reset(task, i, s)
                    e = ScriptedExpert()
                    e.reset(task)
                    for _ in range(200):
                        w.step(e.act(w))
                        if e.phase == "DONE":
                            break
                    ok += w.success(task)
                    length.append(w.step_count)
                    if e.grasp_step is not None:
                        grasp.append(e.grasp_step)
            n_trials = w.layout.n_initial_states * len(seeds)
            res[task] = {"success": f"{ok}/{n_trials}", "steps_mean": float(np.mean(length)),
                         "steps_max": int(np.max(length)),
                         "grasp_step_range": [int(min(grasp)), int(max(grasp))] if grasp else None}
        out["expert"] = res
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
