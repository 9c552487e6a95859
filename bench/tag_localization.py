"""Tag localization against the MuJoCo twin's ground truth (``causeway bench tag_localization``).

Three measurements, through the tag layout a robot uses (tags.yaml) and
the front camera's localization stream (``--size`` px, the sim_node's /camera/front_hd):

* ``calibration``: the camera pose ``causeway calibrate extrinsics --sim`` fits from the reference
  tags, against the MuJoCo camera's — position [mm] and rotation [deg] error.
* ``static``: every initial state (0..7) of every task family, arm at home: one frame each, the
  raw per-frame pose of every object (no smoothing) against the sim's object pose.
* ``moving``: the scripted expert performing each task (the arm moves through the view, the bowl
  and the cob are carried), one frame every ``--every`` policy steps; an occluded tag is a miss.

Position error: ‖p − p_true‖; yaw error: |yaw − yaw_true| wrapped to (−180°, 180°]. Prints a
table; ``--json F`` writes the per-object statistics, ``--png F`` a plot of them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

TASKS = ("button", "plate", "shelf", "corn")


def _stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "median": float(np.median(v)), "max": float(v.max())}


def _frame(world, localizer, calibration, size: int) -> dict[str, tuple[float, float] | None]:
    """{object: (position error mm, yaw error deg) or None when not measured} for one frame."""
    from causeway_core.localizer import yaw_of
    from causeway_core.tags import detect_tags, rotation_from_quat

    img = world.render("front", size=(size, size), tags=True)
    localizer.tracks.clear()
    outcome = localizer.update(detect_tags(img), calibration.pose, calibration.K, calibration.D, 0.0)
    truth = world.object_poses()
    out: dict[str, tuple[float, float] | None] = {}
    for name in localizer.layout.objects:
        if outcome.get(name) != "accepted":
            out[name] = None
            continue
        track = localizer.tracks[name]
        p, q = truth[name]
        dyaw = math.remainder(track.yaw - yaw_of(rotation_from_quat(q)), 2 * math.pi)
        out[name] = (1000 * float(np.linalg.norm(track.position - p)), abs(math.degrees(dyaw)))
    return out


def _fold(acc: dict, frame: dict) -> None:
    for name, r in frame.items():
        a = acc.setdefault(name, {"pos": [], "yaw": [], "missed": 0})
        if r is None:
            a["missed"] += 1
        else:
            a["pos"].append(r[0])
            a["yaw"].append(r[1])


def measure(size: int = 1600, every: int = 5, max_steps: int = 400, tasks=TASKS) -> dict:
    from causeway_core.camera_calibration import CameraCalibration, pinhole_K, solve_camera_pose
    from causeway_core.localizer import LocalizerConfig, TagLocalizer
    from causeway_core.tags import detect_tags, load_tag_layout
    from sim_bridge.expert import ScriptedExpert
    from sim_bridge.world import SimWorld

    layout = load_tag_layout()
    world = SimWorld(render=False)
    try:
        world.reset("button", 0, 0)
        K = pinhole_K(size, size, world.cameras["front"].fovy_deg)
        fit = solve_camera_pose([detect_tags(world.render("front", size=(size, size), tags=True))], layout, K)
        true_pose = world.camera_pose("front")
        d = np.linalg.inv(true_pose) @ fit.pose
        calibration = CameraCalibration("front", "link_base", fit.pose, size, size, K, np.zeros(5), fit.rms_px)
        report = {"size_px": size, "calibration": {
            "position_mm": 1000 * float(np.linalg.norm(d[:3, 3])),
            "rotation_deg": math.degrees(math.acos(float(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1)))),
            "rms_px": fit.rms_px, "tags": list(fit.tags)}}
        localizer = TagLocalizer(layout, LocalizerConfig(smoothing=1.0))
        static: dict = {}
        for task in tasks:
            for k in range(8):
                world.reset(task, k, 0)
                _fold(static, _frame(world, localizer, calibration, size))
        moving: dict = {}
        for task in tasks:
            world.reset(task, 0, 0)
            expert = ScriptedExpert()
            expert.reset(task)
            for step in range(max_steps):
                if step % every == 0:
                    _fold(moving, _frame(world, localizer, calibration, size))
                world.step(expert.act(world))
                if expert.phase == "DONE":
                    break
        for key, acc in (("static", static), ("moving", moving)):
            report[key] = {name: {"position_mm": _stats(a["pos"]), "yaw_deg": _stats(a["yaw"]), "missed": a["missed"]}
                           for name, a in acc.items()}
        return report
    finally:
        world.close()


def plot(report: dict, path: str) -> None:
    """Median and max position error per object, static and moving, against the 5 / 15 mm targets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(report["static"])
    fig, ax = plt.subplots(figsize=(7, 3.2))
    x = np.arange(len(names))
    for i, key in enumerate(("static", "moving")):
        med = [report[key][n]["position_mm"].get("median", np.nan) for n in names]
        top = [report[key][n]["position_mm"].get("max", np.nan) for n in names]
        ax.bar(x + (i - 0.5) * 0.38, top, 0.36, color=("#9ecae1", "#fdae6b")[i], label=f"{key}: max")
        ax.bar(x + (i - 0.5) * 0.38, med, 0.36, color=("#3182bd", "#e6550d")[i], label=f"{key}: median")
    ax.axhline(5, color="k", lw=0.8, ls="--")
    ax.axhline(15, color="k", lw=0.8, ls=":")
    ax.set_xticks(x, names)
    ax.set_ylabel("position error (mm)")
    ax.set_title(f"AprilTag localization vs the twin's ground truth ({report['size_px']} px)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="causeway bench tag_localization", description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=1600, help="localization stream width = height [px]")
    parser.add_argument("--every", type=int, default=5, help="moving: one frame every N policy steps")
    parser.add_argument("--json", default=None, help="write the statistics here")
    parser.add_argument("--png", default=None, help="plot the position errors here")
    args = parser.parse_args(argv)
    report = measure(args.size, args.every)
    c = report["calibration"]
    print(f"calibration ({args.size} px): camera position {c['position_mm']:.2f} mm, rotation {c['rotation_deg']:.3f} deg, "
          f"reprojection {c['rms_px']:.3f} px, reference tags {c['tags']}")
    for key in ("static", "moving"):
        print(f"\n{key}: object  n  missed  position mm (median / max)  yaw deg (median / max)")
        for name, s in report[key].items():
            p, y = s["position_mm"], s["yaw_deg"]
            if p["n"]:
                print(f"  {name:8s} {p['n']:3d} {s['missed']:5d}   {p['median']:6.2f} / {p['max']:6.2f}"
                      f"            {y['median']:5.2f} / {y['max']:5.2f}")
            else:
                print(f"  {name:8s}   0 {s['missed']:5d}   (never measured)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    if args.png:
        plot(report, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
