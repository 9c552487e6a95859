"""Trials per hour of the evaluation harness: local processes vs Ray, 1 vs 2 workers.

    nice .venv/bin/python bench/eval_throughput.py --bundle /tmp/dev-flow --trials 8

Runs the same switch trials (bare + causeway, button→plate / corn→button, timing 30) on each
backend and worker count, each in a fresh results sink, and prints wall time and trials/hour.
Context start-up (model load, MuJoCo build; Ray start) is included, as a real sweep pays it once
per worker. Numbers depend on the machine and on its other load: state both when quoting them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bundle", required=True)
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--target-horizon", type=int, default=40)
    ap.add_argument("--render-size", type=int, default=32)
    ap.add_argument("--configs", default="local:1,local:2,ray:1,ray:2")
    args = ap.parse_args(argv)

    from causeway_core.eval.backends import run_trials
    from causeway_core.eval.config import RenderConfig, load_eval_config, with_overrides
    from causeway_core.eval.context import ContextSpec
    from causeway_core.eval.trials import TrialSpec

    cfg = dataclasses.replace(with_overrides(load_eval_config(), target_horizon=args.target_horizon),
                              render=RenderConfig(size=args.render_size))
    ctx = ContextSpec(args.bundle, "bench", cfg)
    base = [("bare", "button", "plate"), ("causeway", "button", "plate"), ("bare", "corn", "button"),
            ("causeway", "corn", "button")]
    specs = [TrialSpec("switch", "bench", m, a, b, "30", i % 8, i // 8)
             for i in range(args.trials) for (m, a, b) in [base[i % len(base)]]]
    rows = []
    reference = None
    for item in args.configs.split(","):
        backend, workers = item.split(":")
        got = {}
        wall = run_trials(ctx, specs, lambda s, r: got.__setitem__(s.trial_id, r), backend=backend, workers=int(workers))
        errors = sum("error" in r for r in got.values())
        numbers = {k: {kk: vv for kk, vv in v.items() if kk != "wall_s"} for k, v in got.items()}
        same = reference is None or json.dumps(numbers, sort_keys=True) == json.dumps(reference, sort_keys=True)
        reference = reference or numbers
        rows.append({"backend": backend, "workers": int(workers), "trials": len(got), "errors": errors,
                     "wall_s": round(wall, 1), "trials_per_hour": round(len(got) / wall * 3600),
                     "identical_to_first": same})
        print(json.dumps(rows[-1]), flush=True)
    print(json.dumps({"machine": platform.node(), "cpus": os.cpu_count(), "python": sys.version.split()[0],
                      "load_avg": os.getloadavg(), "target_horizon": args.target_horizon,
                      "render_size": args.render_size}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
