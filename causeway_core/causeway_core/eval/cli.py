"""``causeway eval``: the paper's switch protocol, from-scratch success and Sec. III diagnostics in the sim.

    causeway eval run --suite full --bundle checkpoints/sim/flow --label flow --results sweep.jsonl --workers 15
    causeway eval run ... --dry-run                              # only print the trial counts
    causeway eval scratch --bundle ... --label flow --results ...  # from-scratch trials (ρ_B) only
    causeway eval run --bundle ... --pairs plate:button --methods bare,causeway --timings 30
    causeway eval run ... --backend ray --address auto           # same trials, on Ray
    causeway eval escape | tolerance | gate ...                  # diagnostics (same results file format)
    causeway eval make-dev-bundle /tmp/dev-flow --head flow      # UNTRAINED policy for development

``--suite full`` = the from-scratch trials of every task + every ordered pair × the timings of
eval.yaml × initial states × rollouts × every method of eval.yaml (bare, cpg, caa, action,
causeway and the references placement, servo_single, servo_wrist_first): all that the islands
table and Table I of ``causeway report`` need for one head. With the
defaults (4 tasks, 12 pairs, 3 timings, 8 states, 3 rollouts, 8 methods) that is 96 + 6,912 =
7,008 trials. Several heads go into one results file with different ``--label``s.

Every trial is appended to ``--results`` as it finishes; re-running the same command skips
finished trials (and so resumes a stopped sweep). ``causeway report RESULTS`` makes the tables
and plots. ``--device cuda`` decodes the policy on a GPU (passed to the bundle loader as is).
Nothing here imports ROS.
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

from causeway_core.config import ConfigError
from causeway_core.eval.config import METHODS, TIMINGS, load_eval_config, with_overrides

SUITES = ("full",)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--bundle", required=True, help="policy bundle folder (checkpoint + reentry/ + causeway.yaml)")
    p.add_argument("--label", required=True, help="name of the policy/head in the results (e.g. flow)")
    p.add_argument("--results", required=True, help="JSONL results file (appended; resumable)")
    p.add_argument("--config", default=None, help="eval.yaml (default: hardware_config/config/eval.yaml)")
    p.add_argument("--backend", default="local", choices=("serial", "local", "ray"))
    p.add_argument("--workers", type=int, default=2, help="worker processes (local) or CPUs (ray); one thread each")
    p.add_argument("--address", default=None, help="Ray address (default: start Ray on this machine)")
    p.add_argument("--device", default="cpu", help="torch device of the policy (cpu, cuda, cuda:1, ...)")
    p.add_argument("--gain-profile", default=None)
    p.add_argument("--objects", default="ground_truth", choices=("ground_truth", "tags"),
                   help="object poses the controller steers by: the sim's, or tag_localizer's from the AprilTags "
                        "(eval/objects.py)")
    p.add_argument("--initial-states", type=int, default=None)
    p.add_argument("--rollouts", type=int, default=None)
    p.add_argument("--target-horizon", type=int, default=None, help="steps after the switch, and from scratch")
    p.add_argument("--source-horizon", type=int, default=None)
    p.add_argument("--n-action-steps", type=int, default=None,
                   help="actions executed per decoded chunk (default: eval.yaml's, else the bundle's)")
    p.add_argument("--render-size", type=int, default=None, help="square camera images (dev/CI only)")
    p.add_argument("--image-age-steps", type=int, default=None,
                   help="images this many steps older than the joint state (eval.yaml render.image_age_steps)")
    p.add_argument("--limit", type=int, default=None, help="run at most this many pending trials")
    p.add_argument("--dry-run", action="store_true", help="print the trial counts and exit")


def _pairs_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pairs", default=None, help="comma-separated A:B pairs (default: all ordered pairs)")


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="causeway eval", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="Table I sweep: methods x pairs x timings x initial states x rollouts")
    _common(run)
    _pairs_arg(run)
    run.add_argument("--suite", default=None, choices=SUITES,
                     help="full: from-scratch trials + every pair x timing x method of eval.yaml")
    run.add_argument("--methods", default=None, help=f"comma-separated subset of {','.join(METHODS)}")
    run.add_argument("--timings", default=None, help=f"comma-separated subset of {','.join(TIMINGS)}")
    scratch = sub.add_parser("scratch", help="from-scratch success: each task's instruction from each initial state")
    _common(scratch)
    scratch.add_argument("--tasks", default=None, help="comma-separated tasks (default: all)")
    for name, helptext in (("escape", "escape map: states along A x instructions -> reach rate, |F(s)|"),
                           ("tolerance", "entry-basin tolerance sweep around T* (success vs offset)"),
                           ("gate", "gate curve per layer, gradient-write response, and the write site from data")):
        p = sub.add_parser(name, help=helptext)
        _common(p)
        if name != "tolerance":
            _pairs_arg(p)
        if name == "gate":
            p.add_argument("--site-out", default=None, help="YAML file for the chosen write site")
    measure = sub.add_parser("measure-tolerances",
                             help="write a head's S_B(g) tolerances, read off its tolerance sweep, into its bundle")
    measure.add_argument("--bundle", required=True, help="policy bundle folder to write reentry/tolerances.yaml into")
    measure.add_argument("--results", required=True, help="results file holding `causeway eval tolerance` trials")
    measure.add_argument("--label", required=True, help="the head's label in that file")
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


def _subset(arg: str | None, flag: str, known, default) -> tuple[str, ...]:
    if not arg:
        return tuple(default)
    items = tuple(x for x in arg.split(",") if x)
    bad = [x for x in items if x not in known]
    if bad or not items:
        raise SystemExit(f"{flag}: unknown {bad or arg!r}; known {list(known)}")
    return items


def _pairs(args, library) -> list[tuple[str, str]]:
    from causeway_core.eval.trials import task_pairs

    if not getattr(args, "pairs", None):
        return task_pairs(library)
    pairs = []
    for item in args.pairs.split(","):
        a, _, b = item.partition(":")
        if a not in library or b not in library or a == b:
            raise SystemExit(f"--pairs: {item!r} is not a pair of two different known tasks {list(library)}")
        pairs.append((a, b))
    return pairs


def build_specs(args, config, library):
    from causeway_core.eval import diagnostics
    from causeway_core.eval.trials import full_suite, scratch_trials, switch_trials

    proto = config.protocol
    if args.command == "run":
        if args.suite == "full":
            given = [f for f in ("pairs", "methods", "timings") if getattr(args, f)]
            if given:
                raise SystemExit(f"--suite full runs every pair, method and timing of eval.yaml; drop "
                                 f"{', '.join('--' + f for f in given)} (or leave out --suite)")
            return full_suite(args.label, library, config.methods, proto.timings, proto.n_initial_states,
                              proto.rollouts)
        methods = _subset(args.methods, "--methods", METHODS, config.methods)
        timings = _subset(args.timings, "--timings", TIMINGS, proto.timings)
        return switch_trials(args.label, methods, _pairs(args, library), timings, proto.n_initial_states,
                             proto.rollouts)
    if args.command == "scratch":
        tasks = _subset(args.tasks, "--tasks", list(library), list(library))
        return scratch_trials(args.label, tasks, proto.n_initial_states, proto.rollouts)
    if args.command == "escape":
        return diagnostics.escape_trials(args.label, config, library, _pairs(args, library))
    if args.command == "tolerance":
        return diagnostics.tolerance_trials(args.label, config, library)
    return diagnostics.gate_trials(args.label, config, _pairs(args, library))


def count_line(specs) -> str:
    """'7008 trials: scratch 96, switch 6912 (bare 864, ...)' — what a command expands to."""
    from collections import Counter

    kinds = Counter(s.kind for s in specs)
    methods = Counter(s.method for s in specs if s.kind == "switch")
    parts = [f"{k} {n}" + (" (" + ", ".join(f"{m} {c}" for m, c in methods.items()) + ")" if k == "switch" else "")
             for k, n in kinds.items()]
    return f"{len(specs)} trials: " + "; ".join(parts)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0].startswith("--") and argv[0] != "--help":  # `causeway eval --bundle ...` = run
        argv = ["run", *argv]
    args = parse_args(argv)
    if args.command == "measure-tolerances":
        from causeway_core.eval.tolerances import write_measured_tolerances

        try:
            m = write_measured_tolerances(args.bundle, args.results, args.label)
        except ValueError as e:
            raise SystemExit(f"causeway eval measure-tolerances: {e}") from None
        print(f"{args.label}: reference level {m['reference_level']:.2f} ({m['reference_trials']} placements at T*); "
              f"position {1000 * m['position_m']:.0f} mm, approach {m['approach_axis_deg']:.0f} deg, roll "
              f"+{m['roll_positive_rad']:.2f} / -{m['roll_negative_rad']:.2f} rad (resolved: {m['resolved']}); "
              f"wrote {Path(args.bundle) / 'reentry' / 'tolerances.yaml'} and re-made T*")
        return 0
    if args.command == "make-dev-bundle":
        from causeway_core.eval.demos import make_dev_bundle

        path = make_dev_bundle(args.out, head=args.head, image_size=args.image_size)
        print(f"wrote {path} (UNTRAINED policy: development only, never results)")
        return 0

    from causeway_core.eval.backends import ContextError, run_trials
    from causeway_core.eval.context import ContextSpec
    from causeway_core.eval.trials import ResultsFile
    from causeway_core.tasks import load_task_library

    if args.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {args.workers}")
    render = {k: v for k, v in (("size", args.render_size), ("image_age_steps", args.image_age_steps)) if v is not None}
    try:
        config = with_overrides(load_eval_config(args.config), n_initial_states=args.initial_states,
                                rollouts=args.rollouts, target_horizon=args.target_horizon,
                                source_horizon=args.source_horizon, n_action_steps=args.n_action_steps)
        config = dataclasses.replace(config, render=dataclasses.replace(config.render, **render))
    except ConfigError as exc:
        raise SystemExit(f"causeway eval: {exc}") from None
    library = load_task_library()
    specs = build_specs(args, config, library)
    results = ResultsFile(args.results)
    pending = results.pending(specs)
    n_done = len(specs) - len(pending)
    if args.limit is not None:
        pending = pending[: args.limit]
    print(f"[eval] {args.command}: {count_line(specs)}", flush=True)
    if args.dry_run:
        print(f"[eval] dry run: {n_done} already in {results.path}, {len(pending)} would run", flush=True)
        return 0
    if not Path(args.bundle).is_dir():
        raise SystemExit(f"--bundle {args.bundle}: no such folder")
    from causeway_core.eval.demos import is_dev_bundle

    meta_path = Path(str(results.path) + ".meta.jsonl")
    meta = {"command": "causeway eval " + " ".join(shlex.quote(a) for a in argv), "time": time.time(),
            "git_commit": _git_commit(), "bundle": str(args.bundle), "label": args.label,
            "dev_untrained": is_dev_bundle(args.bundle), "config": config.to_dict(), "device": args.device,
            "backend": args.backend, "workers": args.workers, "trials_total": len(specs),
            "trials_pending": len(pending)}
    meta_path.parent.mkdir(parents=True, exist_ok=True)
    with open(meta_path, "a") as fh:
        fh.write(json.dumps(meta) + "\n")
    where = args.backend if args.backend == "serial" else f"{args.backend} x{min(args.workers, max(1, len(pending)))}"
    print(f"[eval] {n_done} already done, running {len(pending)} on {where} ({args.device})", flush=True)
    context = ContextSpec(bundle=str(args.bundle), label=args.label, config=config, device=args.device,
                          gain_profile=args.gain_profile, objects=args.objects)
    counter = {"n": 0, "errors": 0}

    def sink(spec, result):
        results.append(spec, result)
        counter["n"] += 1
        if "error" in result:
            counter["errors"] += 1
            print(f"[eval] trial {spec.trial_id} failed: {result['error']}", flush=True)
        if counter["n"] % 10 == 0 or counter["n"] == len(pending):
            print(f"[eval] {counter['n']}/{len(pending)} done", flush=True)

    try:
        wall = run_trials(context, pending, sink, backend=args.backend, workers=args.workers, address=args.address)
    except ContextError as exc:
        print(f"[eval] stopped after {counter['n']} trials: {exc}", file=sys.stderr, flush=True)
        return 2
    rate = counter["n"] / wall * 3600 if wall > 0 else float("nan")
    print(f"[eval] finished {counter['n']} trials in {wall:.1f} s ({rate:.0f} trials/h), "
          f"{counter['errors']} errors -> {results.path}", flush=True)
    if args.command == "gate":
        from causeway_core.eval.diagnostics import choose_write_site, gate_curve, write_gate_curve

        curve_prefix = Path(results.path).with_suffix("").with_name(Path(results.path).stem + "_curve")
        for path in write_gate_curve(gate_curve(results.latest(), args.label), curve_prefix):
            print(f"[eval] gate curve -> {path}", flush=True)
        choice = choose_write_site(results.latest(), args.label)
        print(json.dumps(choice, indent=2))
        if args.site_out:
            import yaml

            Path(args.site_out).write_text(yaml.safe_dump(choice, sort_keys=False))
    return 1 if counter["errors"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
