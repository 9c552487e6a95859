"""``causeway eval``: the paper's switch protocol and Sec. III diagnostics in the sim.

    causeway eval run --bundle checkpoints/sim/flow --label flow --results docs/results/flow.jsonl
    causeway eval run ... --backend ray --address auto          # same trials, on Ray
    causeway eval escape | tolerance | gate ...                 # diagnostics (same results file format)
    causeway eval make-dev-bundle /tmp/dev-flow --head flow     # UNTRAINED policy for development

Every trial is appended to ``--results`` as it finishes; re-running the same command skips
finished trials. ``causeway report RESULTS`` makes the tables and plots.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

from causeway_core.eval.config import METHODS, TIMINGS, RenderConfig, load_eval_config, with_overrides


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bundle", required=True, help="policy bundle folder (checkpoint + reentry/ + causeway.yaml)")
    p.add_argument("--label", required=True, help="name of the policy/head in the results (e.g. flow)")
    p.add_argument("--results", required=True, help="JSONL results file (appended; resumable)")
    p.add_argument("--config", default=None, help="eval.yaml (default: hardware_config/config/eval.yaml)")
    p.add_argument("--backend", default="local", choices=("serial", "local", "ray"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--address", default=None, help="Ray address (default: start Ray on this machine)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--gain-profile", default=None)
    p.add_argument("--pairs", default=None, help="comma-separated A:B pairs (default: all ordered pairs)")
    p.add_argument("--initial-states", type=int, default=None)
    p.add_argument("--rollouts", type=int, default=None)
    p.add_argument("--target-horizon", type=int, default=None)
    p.add_argument("--source-horizon", type=int, default=None)
    p.add_argument("--render-size", type=int, default=None, help="square camera images (dev/CI only)")
    p.add_argument("--limit", type=int, default=None, help="run at most this many pending trials")


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="causeway eval", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="Table I sweep: methods x pairs x timings x initial states x rollouts")
    _common(run)
    run.add_argument("--methods", default=None, help=f"comma-separated subset of {','.join(METHODS)}")
    run.add_argument("--timings", default=None, help=f"comma-separated subset of {','.join(TIMINGS)}")
    for name, helptext in (("escape", "escape map: states along A x instructions -> reach rate, |F(s)|"),
                           ("tolerance", "entry-basin tolerance sweep around T* (success vs offset)"),
                           ("gate", "gate curve per layer, gradient-write response, and the write site from data")):
        p = sub.add_parser(name, help=helptext)
        _common(p)
        if name == "gate":
            p.add_argument("--site-out", default=None, help="YAML file for the chosen write site")
    dev = sub.add_parser("make-dev-bundle", help="bundle with an UNTRAINED SimVLA (development/CI only)")
    dev.add_argument("out")
    dev.add_argument("--head", default="flow", choices=("parallel", "flow", "diffusion"))
    dev.add_argument("--image-size", type=int, default=32)
    return ap.parse_args(argv)


def _git_commit() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).parent).stdout.strip()
    except Exception:
        return None


def build_specs(args, config, library):
    from causeway_core.eval import diagnostics
    from causeway_core.eval.trials import switch_trials, task_pairs

    pairs = task_pairs(library)
    if args.pairs:
        pairs = []
        for item in args.pairs.split(","):
            a, _, b = item.partition(":")
            if a not in library or b not in library or a == b:
                raise SystemExit(f"--pairs: {item!r} is not a pair of two different known tasks {list(library)}")
            pairs.append((a, b))
    proto = config.protocol
    if args.command == "run":
        methods = tuple(args.methods.split(",")) if args.methods else config.methods
        bad = [m for m in methods if m not in METHODS]
        if bad:
            raise SystemExit(f"--methods: unknown {bad}; known {list(METHODS)}")
        timings = tuple(args.timings.split(",")) if args.timings else proto.timings
        if any(t not in TIMINGS for t in timings):
            raise SystemExit(f"--timings must be a subset of {TIMINGS}")
        return switch_trials(args.label, methods, pairs, timings, proto.n_initial_states, proto.rollouts)
    if args.command == "escape":
        return diagnostics.escape_trials(args.label, config, library, pairs)
    if args.command == "tolerance":
        return diagnostics.tolerance_trials(args.label, config, library)
    return diagnostics.gate_trials(args.label, config, pairs)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0].startswith("--"):
        argv = ["run", *argv]
    args = parse_args(argv)
    if args.command == "make-dev-bundle":
        from causeway_core.eval.demos import make_dev_bundle

        path = make_dev_bundle(args.out, head=args.head, image_size=args.image_size)
        print(f"wrote {path} (UNTRAINED policy: development only, never results)")
        return 0

    from causeway_core.eval.backends import run_trials
    from causeway_core.eval.context import ContextSpec
    from causeway_core.eval.trials import ResultsFile
    from causeway_core.tasks import load_task_library

    config = with_overrides(load_eval_config(args.config), n_initial_states=args.initial_states,
                            rollouts=args.rollouts, target_horizon=args.target_horizon,
                            source_horizon=args.source_horizon)
    if args.render_size is not None:
        config = dataclasses.replace(config, render=RenderConfig(size=args.render_size))
    library = load_task_library()
    specs = build_specs(args, config, library)
    results = ResultsFile(args.results)
    pending = results.pending(specs)
    if args.limit is not None:
        pending = pending[: args.limit]
    from causeway_core.eval.demos import is_dev_bundle

    meta_path = Path(str(results.path) + ".meta.jsonl")
    meta = {"command": "causeway eval " + " ".join(shlex.quote(a) for a in argv), "time": time.time(),
            "git_commit": _git_commit(), "bundle": str(args.bundle), "label": args.label,
            "dev_untrained": is_dev_bundle(args.bundle), "config": config.to_dict(),
            "backend": args.backend, "workers": args.workers, "trials_total": len(specs),
            "trials_pending": len(pending)}
    meta_path.parent.mkdir(parents=True, exist_ok=True)
    with open(meta_path, "a") as fh:
        fh.write(json.dumps(meta) + "\n")
    print(f"[eval] {args.command}: {len(specs)} trials, {len(specs) - len(results.pending(specs))} already done, "
          f"running {len(pending)} on {args.backend} x{args.workers}", flush=True)
    context = ContextSpec(bundle=str(args.bundle), label=args.label, config=config, device=args.device,
                          gain_profile=args.gain_profile)
    counter = {"n": 0, "errors": 0}

    def sink(spec, result):
        results.append(spec, result)
        counter["n"] += 1
        if "error" in result:
            counter["errors"] += 1
            print(f"[eval] trial {spec.trial_id} failed: {result['error']}", flush=True)
        if counter["n"] % 10 == 0 or counter["n"] == len(pending):
            print(f"[eval] {counter['n']}/{len(pending)} done", flush=True)

    wall = run_trials(context, pending, sink, backend=args.backend, workers=args.workers, address=args.address)
    rate = counter["n"] / wall * 3600 if wall > 0 else float("nan")
    print(f"[eval] finished {counter['n']} trials in {wall:.1f} s ({rate:.0f} trials/h), "
          f"{counter['errors']} errors -> {results.path}", flush=True)
    if args.command == "gate":
        from causeway_core.eval.diagnostics import choose_write_site

        choice = choose_write_site(list(results.records()), args.label)
        print(json.dumps(choice, indent=2))
        if args.site_out:
            import yaml

            Path(args.site_out).write_text(yaml.safe_dump(choice, sort_keys=False))
    return 1 if counter["errors"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
