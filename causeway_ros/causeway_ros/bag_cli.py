"""The ``causeway bag``, ``causeway replay`` and ``causeway view`` verbs.

- ``causeway bag repair BAG``: rebuild truncated ``.mcap`` files of a bag directory (or one file)
  and ``metadata.yaml``; prints what was recovered per file. ``causeway bag info BAG``: topics,
  counts, time range and the run's provenance records. ``causeway bag to-lerobot RUNS… --out DATASET``:
  recorded runs → a LeRobotDataset v3, one episode per instruction (:mod:`.bag.to_lerobot`).
- ``causeway replay BAG [--rate R] [--topics T ...] [--live] [--loop] [--clock HZ]``: republish over
  DDS: the sensor topics only, unless named; named command, joint-state and instruction topics go
  to ``/replay/…`` unless ``--live`` (then refused while a driver/controller subscribes).
- ``causeway replay BAG --policy CKPT [--json] [--tolerance RAD]``: re-decode the recorded
  observations offline through the policy node's controller and report the divergence from the
  recorded commands (:mod:`.bag.redecode`); exit 1 when it exceeds the tolerance, 2 on bad input.
- ``causeway view BAG [-o OUT.rrd] [--spawn]``: Rerun recording of the run.

``python -m causeway_ros.bag_cli {bag,replay,view} ...`` runs the same functions.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path


def main_bag(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="causeway bag", description="bag utilities")
    sub = parser.add_subparsers(dest="action", required=True)
    rep = sub.add_parser("repair", help="recover the complete chunks of truncated .mcap files")
    rep.add_argument("bag", type=Path, help="bag directory (repaired in place) or one .mcap file")
    rep.add_argument("--json", action="store_true", help="print the report as JSON")
    info = sub.add_parser("info", help="topics, counts, time range, provenance")
    info.add_argument("bag", type=Path)
    tl = sub.add_parser("to-lerobot", help="recorded runs -> a LeRobotDataset v3 (one episode per instruction)")
    tl.add_argument("runs", type=Path, nargs="+", help="run folders (runs/<run>/ with bag/), bag folders or .mcap files")
    tl.add_argument("--out", type=Path, required=True, help="dataset root to create (must not exist)")
    tl.add_argument("--repo-id", default="causeway/recorded")
    tl.add_argument("--fps", type=float, default=10.0, help="frames per second on the bag's clock (the policy rate)")
    tl.add_argument("--cameras", default="front,wrist", help="comma-separated camera names (/camera/<name>/image_raw)")
    tl.add_argument("--no-images", action="store_true", help="leave the cameras out")
    tl.add_argument("--images", action="store_true", help="store PNG frames instead of video")
    tl.add_argument("--no-objects", action="store_true",
                    help="leave /causeway/objects out (causeway bundle then needs --scene)")
    args = parser.parse_args(argv)
    if args.action == "to-lerobot":
        from .bag.to_lerobot import convert

        try:
            report = convert(args.runs, args.out, repo_id=args.repo_id, fps=args.fps,
                             cameras=[c for c in args.cameras.split(",") if c], images=not args.no_images,
                             video=not args.images, objects=not args.no_objects)
        except (FileNotFoundError, ValueError) as exc:
            print(f"causeway bag to-lerobot: {exc}", file=sys.stderr)
            return 2
        for e in report.episodes:
            print(f"{e['run']}: {e['task']!r} {e['frames']} frames ({e['start_s']:.2f}-{e['end_s']:.2f} s)")
        print(f"wrote {len(report.episodes)} episodes, {report.frames} frames to {args.out}")
        return 0

    if args.action == "repair":
        from .bag.repair import repair_bag

        try:
            reports = repair_bag(args.bag)
        except (FileNotFoundError, ValueError) as exc:
            print(f"causeway bag repair: {exc}", file=sys.stderr)
            return 2
        total = sum(r.recovered_messages for r in reports)
        if args.json:
            print(json.dumps({
                "recovered_messages": total,
                "files": [{"source": str(r.source), "output": str(r.output),
                           "recovered_messages": r.recovered_messages, "recovered_chunks": r.recovered_chunks,
                           "topic_counts": r.topic_counts, "bytes_dropped": r.bytes_dropped,
                           "stop_reason": r.stop_reason, "already_complete": r.already_complete}
                          for r in reports],
            }, indent=2))
        else:
            for r in reports:
                print(r.line())
            print(f"recovered {total} messages in total")
        return 0

    from .bag.reader import bag_topics, read_run_metadata, resolve_files

    try:
        files = resolve_files(args.bag)
    except (FileNotFoundError, ValueError) as exc:
        print(f"causeway bag info: {exc}", file=sys.stderr)
        return 2
    topics = bag_topics(files)
    print(f"bag: {args.bag}  files: {[f.name for f in files]}")
    for t in topics.values():
        print(f"  {t.name:50s} {t.type:40s} {t.message_count:8d}")
    run = read_run_metadata(files).get("causeway_run", {})
    for key in ("git_revision", "policy_checkpoint", "policy_checkpoint_sha256", "parameters"):
        if key in run:
            print(f"  {key}: {run[key]}")
    return 0


def main_replay(argv: list[str] | None = None) -> int:
    from .bag.divergence import ALLOWED_SHARE, DEFAULT_GRIPPER_TOLERANCE, DEFAULT_TOLERANCE_RAD

    parser = argparse.ArgumentParser(
        prog="causeway replay",
        description="republish a bag over DDS with its original timing; with --policy, re-decode it offline "
                    "and report the divergence from the recorded commands")
    parser.add_argument("bag", type=Path)
    offline = parser.add_argument_group("offline re-decode (--policy)")
    offline.add_argument("--policy", type=Path, default=None, metavar="CKPT",
                         help="policy bundle to re-decode the recorded observations with")
    offline.add_argument("--json", action="store_true", help="print the divergence report as JSON")
    offline.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE_RAD, metavar="RAD",
                         help=f"a command diverges when a joint differs by more than RAD (default "
                              f"{DEFAULT_TOLERANCE_RAD}: the same checkpoint and code re-decode to < 1e-3, another "
                              f"checkpoint, gain profile or noise seed moves most commands by more); exit 1 when "
                              f"more than {100 * ALLOWED_SHARE:g}%% diverge")
    offline.add_argument("--gripper-tolerance", type=float, default=DEFAULT_GRIPPER_TOLERANCE,
                         help=f"the same for the gripper closure, 0 open .. 1 closed (default {DEFAULT_GRIPPER_TOLERANCE})")
    offline.add_argument("--device", default="cpu", help="torch device for the policy")
    offline.add_argument("--method", choices=["causeway", "bare"], default=None, help="override the recorded method")
    offline.add_argument("--gain-profile", default=None, help="override the recorded gain profile")
    offline.add_argument("--noise-seed", type=int, default=None, help="override the recorded noise_seed")
    parser.add_argument("--rate", type=float, default=1.0, help="time scale (2 = twice as fast)")
    parser.add_argument("--topics", nargs="+", default=None,
                        help="these topics (default: the sensor topics: cameras, camera_info, /causeway/objects); "
                             "command, /joint_states and /causeway/instruction topics only when named here, and "
                             "then under /replay/... unless --live")
    parser.add_argument("--live", action="store_true",
                        help="publish named command, /joint_states and /causeway/instruction topics on their own "
                             "names; a command topic is refused while a driver or controller subscribes to it")
    parser.add_argument("--loop", action="store_true", help="start over at the end")
    parser.add_argument("--clock", type=float, default=0.0, metavar="HZ",
                        help="publish /clock from the bag time at HZ (for use_sim_time)")
    parser.add_argument("--discovery-wait", type=float, default=1.0, help="seconds to wait before the first message")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                        help="first wait up to S seconds until every replayed topic has a subscriber")
    args = parser.parse_args(argv)
    if args.policy is not None:
        return _redecode(args)

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .bag.replay import ReplayConfig, replay

    try:
        config = ReplayConfig(rate=args.rate, topics=tuple(args.topics) if args.topics else None,
                              loop=args.loop, clock_hz=args.clock, discovery_wait_s=args.discovery_wait,
                              wait_for_subscribers_s=args.wait_for_subscribers, live=args.live)
    except ValueError as exc:
        parser.error(str(exc))
    stop = {"flag": False}

    def on_signal(_signum, _frame) -> None:
        stop["flag"] = True

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    try:
        report = replay(args.bag, config, should_stop=lambda: stop["flag"])
    except (FileNotFoundError, ValueError) as exc:
        print(f"causeway replay: {exc}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        rclpy.try_shutdown()
    print(f"replayed {sum(report.published.values())} messages in {report.wall_s:.2f} s "
          f"({report.passes} pass(es), rate {args.rate}): " +
          ", ".join(f"{report.outputs.get(t, t)}={n}" for t, n in sorted(report.published.items())) +
          (f"; /clock ticks={report.clock_ticks}" if args.clock else ""))
    return 0


def _redecode(args: argparse.Namespace) -> int:
    import contextlib

    from .bag.redecode import RedecodeConfig, redecode

    try:
        config = RedecodeConfig(policy=args.policy, device=args.device, method=args.method,
                                gain_profile=args.gain_profile, noise_seed=args.noise_seed,
                                tolerance_rad=args.tolerance, gripper_tolerance=args.gripper_tolerance)
        with contextlib.redirect_stdout(sys.stderr):  # loaders print; stdout is the report (--json)
            report = redecode(args.bag, config)
    except (FileNotFoundError, ValueError) as exc:
        print(f"causeway replay: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(report.to_dict(), indent=2) if args.json else report.summary())
    return 0 if report.passed else 1


def main_view(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="causeway view", description="write a Rerun recording (.rrd) of a bag")
    parser.add_argument("bag", type=Path)
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="output .rrd (default: <run dir>/run.rrd beside the bag)")
    parser.add_argument("--spawn", action="store_true", help="also open the Rerun viewer (needs a display)")
    parser.add_argument("--image-every-n", type=int, default=1, help="log every Nth camera frame")
    args = parser.parse_args(argv)
    from .bag.view import ViewConfig, write_view

    try:
        result = write_view(args.bag, ViewConfig(output=args.output, spawn=args.spawn,
                                                 image_every_n=args.image_every_n))
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"causeway view: {exc}", file=sys.stderr)
        return 2
    print(result.line())
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    verbs = {"bag": main_bag, "replay": main_replay, "view": main_view}
    if not argv or argv[0] not in verbs:
        print(f"usage: python -m causeway_ros.bag_cli {{{','.join(verbs)}}} ...", file=sys.stderr)
        return 2
    return verbs[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
