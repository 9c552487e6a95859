"""Trace one from-scratch button trial: TCP minus the button's pose (mm) and the executed action's
translation (mm per step), every ``--every`` steps (issue 6 diagnosis of the button failures).

The trial is the harness's own (``start_bare`` + ``Driver``), so LABEL matters: the trial seed, and
with it the flow head's sampling noise, is derived from the spec, policy label included.

    python scripts/button_trace.py checkpoints/sim/flow 4 0 mix360-flow
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("bundle")
    p.add_argument("init_index", type=int)
    p.add_argument("rollout", type=int)
    p.add_argument("label", help="policy label of the trial (it sets the trial's seed)")
    p.add_argument("--steps", type=int, default=120)
    p.add_argument("--every", type=int, default=5, help="print every N steps")
    a = p.parse_args()

    from causeway_core.eval.config import load_eval_config
    from causeway_core.eval.context import ContextSpec, build_context
    from causeway_core.eval.rollout import start_bare
    from causeway_core.eval.trials import TrialSpec

    ctx = build_context(ContextSpec(bundle=a.bundle, label=a.label, config=load_eval_config()))
    spec = TrialSpec("scratch", a.label, "bare", None, "button", "scratch", a.init_index, a.rollout)
    driver = start_bare(spec, ctx, "button")
    world = ctx.world
    for t in range(a.steps):
        driver.step()
        tcp, _ = world.ee_pose()
        button, _ = world.object_pose("button")
        pressed = world.success("button")
        if t % a.every == 0 or pressed:
            print(f"step {t:3d} tcp-button {np.round((tcp - button) * 1000, 1)} mm  tcp z {tcp[2] * 1000:.1f} mm  "
                  f"action xyz {np.round(driver.last_action[:3] * 1000, 2)} mm  pressed={pressed}")
        if pressed:
            break


if __name__ == "__main__":
    main()
