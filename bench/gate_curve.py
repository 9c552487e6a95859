"""Gate curve per head (paper Sec. III-E, Fig. 4): ‖Δa‖ vs hand–object distance.

For each head, runs ``causeway eval gate`` (the harness's gate trials: every ordered pair (A, B) ×
the probe steps of eval.yaml ``diagnostics.gate_steps`` × initial states × rollouts; see
:mod:`causeway_core.eval.diagnostics` for what one trial measures), then bins the finished
trials by hand–object distance (:func:`~causeway_core.eval.diagnostics.gate_curve`) and writes,
under ``--out``:

    gate_<head>.jsonl (+ .meta.jsonl)   the trials (resumable: re-running skips finished ones)
    gate_<head>.json / .csv / .png      the binned curve (median, IQR) and its plot
    gate_<head>_site.yaml               the data-driven write site (``--site-out``)

    python bench/gate_curve.py --heads parallel,flow,diffusion --initial-states 2 --rollouts 1
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from causeway_core.paths import REPO_ROOT


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="bench/gate_curve.py", description=__doc__.splitlines()[0])
    ap.add_argument("--heads", default="parallel,flow,diffusion")
    ap.add_argument("--bundles", type=Path, default=REPO_ROOT / "checkpoints" / "sim",
                    help="folder holding one policy bundle per head (<bundles>/<head>)")
    ap.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "results" / "policies")
    ap.add_argument("--pairs", default=None, help="A:B,... (default: all ordered pairs)")
    ap.add_argument("--initial-states", type=int, default=2)
    ap.add_argument("--rollouts", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--backend", default="local", choices=("serial", "local", "ray"))
    ap.add_argument("--render-size", type=int, default=None, help="square camera images (dev only)")
    args = ap.parse_args(argv)

    from causeway_core.eval.cli import main as eval_main
    from causeway_core.eval.diagnostics import gate_curve, write_gate_curve
    from causeway_core.eval.trials import ResultsFile

    args.out.mkdir(parents=True, exist_ok=True)
    status = 0
    for head in [h for h in args.heads.split(",") if h]:
        bundle = args.bundles / head
        if not (bundle / "config.json").is_file():
            raise SystemExit(f"{bundle}: no policy bundle for head {head!r}")
        results = args.out / f"gate_{head}.jsonl"
        gate_argv = ["gate", "--bundle", str(bundle), "--label", head, "--results", str(results),
                     "--initial-states", str(args.initial_states), "--rollouts", str(args.rollouts),
                     "--workers", str(args.workers), "--backend", args.backend,
                     "--site-out", str(args.out / f"gate_{head}_site.yaml")]
        if args.pairs:
            gate_argv += ["--pairs", args.pairs]
        if args.render_size:
            gate_argv += ["--render-size", str(args.render_size)]
        t0 = time.perf_counter()
        rc = eval_main(gate_argv)
        wall = time.perf_counter() - t0
        status = max(status, rc)
        latest = {}
        for r in ResultsFile(results).records():
            latest[r["trial_id"]] = r  # a re-run appends nothing for finished trials; keep the last
        curve = gate_curve(list(latest.values()), head)
        curve["command"] = "python bench/gate_curve.py " + " ".join(shlex.quote(a) for a in argv)
        curve["eval_command"] = "causeway eval " + " ".join(shlex.quote(a) for a in gate_argv)
        paths = write_gate_curve(curve, args.out / f"gate_{head}")
        print(f"[gate] {head}: {curve['n_trials']} trials ({wall:.0f} s) -> " + ", ".join(map(str, paths)))
        print(json.dumps({"write_site": curve["site_choice"]["write_site"],
                          "bins": [(b["lo_m"], b["n"], round(b["delta_a_m"]["median"], 6),
                                    round(b["noise_floor_m"]["median"], 6)) for b in curve["bins"]]}))
    return status


if __name__ == "__main__":
    raise SystemExit(main())
