"""Tag localization against the MuJoCo twin's ground truth (``causeway bench tag_localization``).

Measurements through the tag layout a robot uses (tags.yaml). The front camera's localization
stream (``--size`` px, the sim_node's /camera/front_hd):

* ``calibration``: the camera pose ``causeway calibrate extrinsics --sim`` fits from the reference
  tags, against the MuJoCo camera's — position [mm] and rotation [deg] error.
* ``static``: every initial state (0..7) of every task family, arm at home: one frame each, the
  raw per-frame pose of every object (no smoothing) against the sim's object pose.
* ``moving``: the scripted expert performing each task (the arm moves through the view, the bowl
  and the cob are carried), one frame every ``--every`` policy steps; an occluded tag is a miss.

The wrist camera (``--wrist-size`` px, on the flange; its pose at a frame is FK_link6(q) of the
measured joints times the hand-eye calibration):

* ``hand_eye``: the camera's pose in link6 that ``causeway calibrate hand-eye --sim`` fits (six
  views of the reference tags), against MuJoCo's (the camera in its link6 body's frame).
* ``wrist_static``: every initial state of every task family from two arm poses (home, and the
  TCP raised to an overview at (0.40, 0, 0.45) m): the objects in view.
* ``wrist_moving``: the expert's runs as above, seen from the wrist (objects leave the view as
  the hand approaches; misses are counted, not errors).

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


def _frame(world, localizer, calibration, size: int, kin=None) -> dict[str, tuple[float, float] | None]:
    """{object: (position error mm, yaw error deg) or None when not measured} for one frame of
    ``calibration``'s camera (on the flange: posed by ``kin``'s FK of the measured joints)."""
    from causeway_core.localizer import yaw_of
    from causeway_core.tags import detect_tags, rotation_from_quat, transform

    img = world.render(calibration.name, size=(size, size), tags=True)
    localizer.tracks.clear()
    T_base_camera = (calibration.base_pose(transform(*kin.frame_pose(world.arm_q(), calibration.parent)))
                     if calibration.on_arm else calibration.pose)
    outcome = localizer.update(detect_tags(img), T_base_camera, calibration.K, calibration.D, 0.0)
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


def _rotation_deg(d: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))))


def _runs(world, localizer, calibration, size: int, every: int, max_steps: int, tasks, kin=None) -> dict:
    """Frames along the scripted expert's run of each task (initial state 0)."""
    from sim_bridge.expert import ScriptedExpert

    acc: dict = {}
    for task in tasks:
        world.reset(task, 0, 0)
        expert = ScriptedExpert()
        expert.reset(task)
        for step in range(max_steps):
            if step % every == 0:
                _fold(acc, _frame(world, localizer, calibration, size, kin))
            world.step(expert.act(world))
            if expert.phase == "DONE":
                break
    return acc


def _hand_eye(world, kin, size: int) -> tuple[dict, object]:
    """``causeway calibrate hand-eye --sim``'s fit against MuJoCo's wrist mount."""
    from causeway_core.camera_calibration import CameraCalibration, solve_camera_pose
    from causeway_core.tags import detect_tags, load_tag_layout, transform
    from causeway_ros.calibrate_cli import sim_views

    layout = load_tag_layout()
    images, joints, K, _D, _size = sim_views(size)
    fit = solve_camera_pose([detect_tags(img) for img in images], layout, K, min_frames=3,
                            parent_poses=[transform(*kin.frame_pose(q, "link6")) for q in joints])
    world.reset("button", 0, 0)
    body = world.model.body("link6").id
    T_base_link6 = transform(world.data.xpos[body], world.data.xmat[body].reshape(3, 3))  # MuJoCo's, not FK's
    d = np.linalg.inv(np.linalg.inv(T_base_link6) @ world.camera_pose("wrist")) @ fit.pose
    return ({"position_mm": 1000 * float(np.linalg.norm(d[:3, 3])), "rotation_deg": _rotation_deg(d),
             "rms_px": fit.rms_px, "worst_frame_rms_px": fit.worst_frame_rms_px, "views": fit.frames,
             "tags": list(fit.tags)},
            CameraCalibration("wrist", "link6", fit.pose, size, size, K, np.zeros(5), fit.rms_px))


WRIST_OVERVIEW_M = (0.40, 0.0, 0.45)  # TCP of the wrist's second static view (gripper down)


def measure(size: int = 1600, every: int = 5, max_steps: int = 400, tasks=TASKS, wrist_size: int = 800) -> dict:
    from causeway_core.camera_calibration import CameraCalibration, pinhole_K, solve_camera_pose
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.localizer import LocalizerConfig, TagLocalizer
    from causeway_core.tags import detect_tags, load_tag_layout
    from sim_bridge.world import SimWorld

    layout = load_tag_layout()
    kin = XArm6Kinematics()
    world = SimWorld(render=False)
    try:
        world.reset("button", 0, 0)
        K = pinhole_K(size, size, world.cameras["front"].fovy_deg)
        fit = solve_camera_pose([detect_tags(world.render("front", size=(size, size), tags=True))], layout, K)
        d = np.linalg.inv(world.camera_pose("front")) @ fit.pose
        calibration = CameraCalibration("front", "link_base", fit.pose, size, size, K, np.zeros(5), fit.rms_px)
        report = {"size_px": size, "wrist_size_px": wrist_size, "calibration": {
            "position_mm": 1000 * float(np.linalg.norm(d[:3, 3])), "rotation_deg": _rotation_deg(d),
            "rms_px": fit.rms_px, "tags": list(fit.tags)}}
        report["hand_eye"], wrist = _hand_eye(world, kin, wrist_size)
        localizer = TagLocalizer(layout, LocalizerConfig(smoothing=1.0))
        static: dict = {}
        wrist_static: dict = {}
        for task in tasks:
            for k in range(8):
                world.reset(task, k, 0)
                _fold(static, _frame(world, localizer, calibration, size))
                _fold(wrist_static, _frame(world, localizer, wrist, wrist_size, kin))
                q_home = world.arm_q()
                ik = kin.ik(np.asarray(WRIST_OVERVIEW_M), kin.fk(q_home)[1], q_home)
                world.set_joint_state(ik.q)
                _fold(wrist_static, _frame(world, localizer, wrist, wrist_size, kin))
        acc = {"static": static, "wrist_static": wrist_static,
               "moving": _runs(world, localizer, calibration, size, every, max_steps, tasks),
               "wrist_moving": _runs(world, localizer, wrist, wrist_size, every, max_steps, tasks, kin)}
        for key, a_key in acc.items():
            report[key] = {name: {"position_mm": _stats(a["pos"]), "yaw_deg": _stats(a["yaw"]), "missed": a["missed"]}
                           for name, a in a_key.items()}
        return report
    finally:
        world.close()


def plot(report: dict, path: str) -> None:
    """Median and max position error per object, front and wrist, static and moving, against the
    5 / 15 mm targets (an object a camera never measured has no bar)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = ("static", "moving", "wrist_static", "wrist_moving")
    light, dark = ("#9ecae1", "#fdae6b", "#a1d99b", "#bcbddc"), ("#3182bd", "#e6550d", "#31a354", "#756bb1")
    names = list(report["static"])
    fig, ax = plt.subplots(figsize=(8, 3.4))
    x = np.arange(len(names))
    w = 0.2
    for i, key in enumerate(keys):
        med = [report[key].get(n, {}).get("position_mm", {}).get("median", np.nan) for n in names]
        top = [report[key].get(n, {}).get("position_mm", {}).get("max", np.nan) for n in names]
        label = key.replace("wrist_", "wrist ") if key.startswith("wrist") else f"front {key}"
        ax.bar(x + (i - 1.5) * w, top, w * 0.95, color=light[i], label=f"{label}: max")
        ax.bar(x + (i - 1.5) * w, med, w * 0.95, color=dark[i], label=f"{label}: median")
    ax.axhline(5, color="k", lw=0.8, ls="--")
    ax.axhline(15, color="k", lw=0.8, ls=":")
    ax.set_xticks(x, names)
    ax.set_ylabel("position error (mm)")
    ax.set_title(f"AprilTag localization vs the twin's ground truth (front {report['size_px']} px, "
                 f"wrist {report['wrist_size_px']} px)", fontsize=9)
    ax.legend(fontsize=6, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="causeway bench tag_localization", description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=1600, help="localization stream width = height [px]")
    parser.add_argument("--wrist-size", type=int, default=800, help="the wrist camera's stream width = height [px]")
    parser.add_argument("--every", type=int, default=5, help="moving: one frame every N policy steps")
    parser.add_argument("--json", default=None, help="write the statistics here")
    parser.add_argument("--png", default=None, help="plot the position errors here")
    args = parser.parse_args(argv)
    report = measure(args.size, args.every, wrist_size=args.wrist_size)
    c = report["calibration"]
    print(f"calibration ({args.size} px): camera position {c['position_mm']:.2f} mm, rotation {c['rotation_deg']:.3f} deg, "
          f"reprojection {c['rms_px']:.3f} px, reference tags {c['tags']}")
    h = report["hand_eye"]
    print(f"hand-eye ({args.wrist_size} px, {h['views']} views): wrist camera in link6 {h['position_mm']:.2f} mm, "
          f"rotation {h['rotation_deg']:.3f} deg, reprojection {h['rms_px']:.3f} px (worst view "
          f"{h['worst_frame_rms_px']:.3f} px), reference tags {h['tags']}")
    for key in ("static", "moving", "wrist_static", "wrist_moving"):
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
