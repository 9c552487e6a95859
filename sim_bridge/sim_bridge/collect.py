"""``causeway collect``: scripted-expert demonstrations as a LeRobotDataset v3 on local disk.

Paper Sec. VI: 30 demonstrations per task on the real robot; the sim default is the same. Each
episode: reset(task, init_index = episode % 8, seed = base seed + episode // 8), run the scripted
expert until it reports DONE (or ``--max-steps``), record every policy step (10 Hz). Only
successful episodes are saved (failures are counted and reported).

Two options widen the states the demonstrations cover, so an imitation policy sees how the expert
recovers from where its own small errors take it (compounding error; the labels stay the
expert's clean actions):
  --grasp-aim-range LOW,HIGH  per episode, the TCP height the expert grasps the bowl or cob at,
                              relative to the object's centre, drawn uniformly (m). The expert
                              closes wherever it stops within its reach tolerance, so the grasps
                              land 0-5 mm above the aim. Default: the expert's fixed aims.
  --action-noise SIGMA        DART (Laskey et al., CoRL 2017): Gaussian noise of SIGMA m per axis
                              added to the *executed* translation while the expert moves; the
                              recorded action is the expert's own.
  --rotation-noise SIGMA      the same on the executed rotation (rad per axis of the rotation
                              vector): the hand tilts and rolls off the expert's top-down
                              orientation and the recorded actions turn it back, so the demos
                              visit orientations around the demonstrated ones, not one axis.
  --start-spread P,TILT,YAW   per episode the arm starts off the home pose: the TCP moved by up to
                              P m per axis, tilted by up to TILT deg about a random horizontal axis
                              and yawed by up to YAW deg (uniform draws; IK from home); the expert
                              plans from there. The scene (objects) is the initial state's.
A third makes the corn demos turn one way (``ExpertConfig.corn_grasp_yaw``):
  --corn-grasp-yaw RAD        of the two TCP yaws across the cob, the expert grasps at the one
                              nearest this world yaw (default: nearest the TCP's current yaw,
                              which turns +90 deg or -90 deg in look-alike scenes).
A fourth records the expert in the states a trained policy's own mistakes lead to:
  --takeover BUNDLE --takeover-after LOW,HIGH
                              expert takeover (HG-DAgger, Kelly et al., ICRA 2019): per episode the
                              policy bundle's bare policy drives for N ~ U{LOW..HIGH} steps (the
                              eval harness's closed loop, not recorded), then the expert resets
                              its phase from that state and finishes the task; only the expert's
                              part is recorded, and only if it succeeds. Episodes the policy
                              finishes itself are skipped (counted as ``policy_done``).

Features (lerobot 0.6.1 ``LeRobotDataset.create``):
  observation.images.front / .wrist  224x224x3 uint8 (video by default, PNG with --images)
  observation.state        (8,)  joint1..6, drive_joint (rad), gripper closure [0,1]
  observation.ee_pose      (7,)  TCP p (m) + quaternion (x,y,z,w) in link_base
  observation.object_poses (42,) for button, bowl, plate, shelf, corn, drawer: p (3) + quat xyzw (4)
  action                   (7,)  [dx,dy,dz,drx,dry,drz,g] (DESIGN.md §6)
  task                     the instruction string from the shared task library
With --no-render the image features are omitted (fast; for tests and sweeps).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402

# The dataset layout is causeway_core's (shared with `causeway bag to-lerobot`); re-exported here.
from causeway_core.dataset_format import (  # noqa: E402,F401
    ACTION_NAMES, EE_POSE_NAMES, OBJECT_POSE_NAMES, STATE_NAMES, dataset_features, make_frame,
)
from causeway_core.dataset_format import OBJECT_NAMES as _DATASET_OBJECTS  # noqa: E402
from sim_bridge.scene import OBJECT_NAMES  # noqa: E402
from sim_bridge.tasks import SIM_TASKS  # noqa: E402

assert tuple(OBJECT_NAMES) == _DATASET_OBJECTS, "the sim's objects must be the dataset layout's, in order"


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).reshape(9))
    return np.array([q[1], q[2], q[3], q[0]])


def frame_from(obs: dict, action: np.ndarray, instruction: str, render: bool) -> dict:
    state = np.concatenate([obs["joint_positions"], [obs["gripper"]]])
    ee = np.concatenate([obs["ee_position"], _quat_xyzw(obs["ee_rotation"])])
    images = {cam: obs["images"][cam] for cam in ("front", "wrist")} if render else None
    return make_frame(state, ee, obs["objects"], action, instruction, images)


def instruction_of(task: str) -> str:
    from causeway_core.tasks import load_task_library

    return load_task_library()[task].instruction


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="causeway collect", description=__doc__.split("\n")[0])
    p.add_argument("--tasks", default=",".join(SIM_TASKS), help="comma-separated task names")
    p.add_argument("--episodes-per-task", type=int, default=30)
    p.add_argument("--out", default="data/sim_demos", help="dataset root directory (must not exist)")
    p.add_argument("--repo-id", default="causeway/sim_demos")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=200)
    p.add_argument("--no-render", action="store_true", help="omit camera images")
    p.add_argument("--images", action="store_true", help="store PNG frames instead of video")
    p.add_argument("--grasp-aim-range", default=None, metavar="LOW,HIGH",
                   help="per-episode grasp aim, TCP z relative to the bowl/cob centre (m), drawn uniformly")
    p.add_argument("--action-noise", type=float, default=0.0, metavar="SIGMA",
                   help="DART noise on the executed translation while the expert moves (m per axis)")
    p.add_argument("--rotation-noise", type=float, default=0.0, metavar="SIGMA",
                   help="DART noise on the executed rotation while the expert moves (rad per axis)")
    p.add_argument("--start-spread", default=None, metavar="P,TILT,YAW",
                   help="start off home: TCP offset up to P m per axis, tilt up to TILT deg, yaw up to YAW deg")
    p.add_argument("--corn-grasp-yaw", type=float, default=None, metavar="RAD",
                   help="grasp the cob at the TCP yaw across it nearest this world yaw (rad)")
    p.add_argument("--takeover", default=None, metavar="BUNDLE",
                   help="expert takeover: this policy bundle drives first (see --takeover-after)")
    p.add_argument("--takeover-after", default=None, metavar="LOW,HIGH",
                   help="steps the policy drives before the expert takes over, drawn uniformly per episode")
    a = p.parse_args(argv)
    a.grasp_aim = None
    if a.grasp_aim_range is not None:
        try:
            low, high = (float(x) for x in a.grasp_aim_range.split(","))
        except ValueError:
            p.error(f"--grasp-aim-range must be LOW,HIGH in metres, got {a.grasp_aim_range!r}")
        if not -0.02 <= low <= high <= 0.015:
            p.error(f"--grasp-aim-range must satisfy -0.02 <= LOW <= HIGH <= 0.015 m, got {low},{high}")
        a.grasp_aim = (low, high)
    if not 0.0 <= a.action_noise <= 0.005:
        p.error(f"--action-noise must be in [0, 0.005] m, got {a.action_noise}")
    if not 0.0 <= a.rotation_noise <= 0.05:
        p.error(f"--rotation-noise must be in [0, 0.05] rad, got {a.rotation_noise}")
    a.start = None
    if a.start_spread is not None:
        try:
            pos, tilt, yaw = (float(x) for x in a.start_spread.split(","))
        except ValueError:
            p.error(f"--start-spread must be P,TILT,YAW (m, deg, deg), got {a.start_spread!r}")
        if not (0.0 <= pos <= 0.15 and 0.0 <= tilt <= 30.0 and 0.0 <= yaw <= 90.0):
            p.error(f"--start-spread must satisfy 0 <= P <= 0.15 m, 0 <= TILT <= 30 deg, 0 <= YAW <= 90 deg, got {a.start_spread}")
        a.start = (pos, math.radians(tilt), math.radians(yaw))
    a.lead_steps = None
    if (a.takeover is None) != (a.takeover_after is None):
        p.error("--takeover and --takeover-after go together")
    if a.takeover_after is not None:
        try:
            low, high = (int(x) for x in a.takeover_after.split(","))
        except ValueError:
            p.error(f"--takeover-after must be LOW,HIGH in steps, got {a.takeover_after!r}")
        if not 0 <= low <= high:
            p.error(f"--takeover-after must satisfy 0 <= LOW <= HIGH, got {low},{high}")
        if not Path(a.takeover).is_dir():
            p.error(f"--takeover {a.takeover}: not a policy bundle folder")
        if a.no_render:
            p.error("--takeover needs the camera images (the policy sees them): drop --no-render")
        a.lead_steps = (low, high)
    a.task_list = [t.strip() for t in a.tasks.split(",") if t.strip()]
    for t in a.task_list:
        if t not in SIM_TASKS:
            p.error(f"unknown task {t!r}; choose from {','.join(SIM_TASKS)}")
    if a.episodes_per_task < 1:
        p.error("--episodes-per-task must be >= 1")
    return a


def episode_expert(grasp_aim: tuple[float, float] | None, rng: np.random.Generator,
                   corn_grasp_yaw: float | None = None):
    """The scripted expert of one episode: the default one, or one whose grasp aim is drawn."""
    from sim_bridge.expert import ExpertConfig, ScriptedExpert

    if grasp_aim is None:
        return ScriptedExpert(ExpertConfig(corn_grasp_yaw=corn_grasp_yaw)), None
    dz = float(rng.uniform(*grasp_aim))
    return ScriptedExpert(ExpertConfig(bowl_grasp_dz=dz, corn_grasp_dz=dz, corn_grasp_yaw=corn_grasp_yaw)), dz


def executed_action(action: np.ndarray, sigma: float, rng: np.random.Generator,
                    sigma_rot: float = 0.0) -> np.ndarray:
    """DART: the expert's action with N(0, sigma^2) added to its translation while it translates,
    and N(0, sigma_rot^2) to its rotation vector while it moves at all (a still expert, DONE or
    pressing, is left alone; with sigma_rot 0 the draws are the translation-only option's)."""
    out = np.array(action, dtype=float)
    if sigma > 0.0 and np.any(action[:3]):
        out[:3] += rng.normal(0.0, sigma, size=3)
    if sigma_rot > 0.0 and np.any(action[:6]):
        out[3:6] += rng.normal(0.0, sigma_rot, size=3)
    return out


def start_pose(world, spread: tuple[float, float, float], rng: np.random.Generator) -> dict:
    """Move the arm off home for one episode (``--start-spread``): TCP offset uniform in
    [-P, P]^3 (m, link_base), the orientation tilted by U(0, TILT) about a random horizontal axis
    and yawed by U(-YAW, YAW) about world z, then IK from home. Returns what was drawn."""
    from causeway_core.geometry import so3_exp

    pos, tilt, yaw = spread
    p, R = world.ee_pose()
    axis = rng.normal(size=2)
    axis = np.r_[axis / np.linalg.norm(axis), 0.0]
    dp = rng.uniform(-pos, pos, size=3)
    t, y = float(rng.uniform(0.0, tilt)), float(rng.uniform(-yaw, yaw))
    R_new = so3_exp(np.array([0.0, 0.0, y])) @ so3_exp(t * axis) @ R
    res = world.kin.ik(p + dp, R_new, world.arm_q())
    if not res.converged:
        return {"converged": False}
    world.set_joint_state(res.q, 0.0)
    return {"converged": True, "offset_m": dp.tolist(), "tilt_rad": t, "yaw_rad": y}


def policy_lead(ctx, task: str, init_index: int, seed: int, steps: int, torch_seed: int) -> bool:
    """Reset the scene for ``task`` at (init_index, seed) and let the bundle's bare policy drive it
    for ``steps`` steps (the eval harness's :class:`~causeway_core.eval.rollout.Driver`): True if
    the policy finished the task itself on the way."""
    from causeway_core.eval.rollout import start_bare
    from causeway_core.eval.trials import TrialSpec

    spec = TrialSpec(kind="scratch", policy="takeover", method="bare", source=None, target=task,
                     timing="scratch", init_index=init_index, rollout=seed)
    driver = start_bare(spec, ctx, task, seed=torch_seed)
    for _ in range(steps):
        driver.step()
        if ctx.world.success(task):
            return True
    return False


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from sim_bridge.world import SimWorld

    out = Path(args.out)
    if out.exists():
        print(f"error: {out} exists; choose a new --out", file=sys.stderr)
        return 2
    render = not args.no_render
    ctx = None
    if args.takeover is not None:  # the eval harness's context: its world, the bundle's policy
        from causeway_core.eval.config import load_eval_config
        from causeway_core.eval.context import ContextSpec, build_context

        ctx = build_context(ContextSpec(bundle=args.takeover, label="takeover", config=load_eval_config()))
        world = ctx.world
    else:
        world = SimWorld(render=render)
    fps = round(1.0 / world.dt)
    ds = LeRobotDataset.create(
        repo_id=args.repo_id, fps=fps, root=out, robot_type="xarm6",
        features=dataset_features(render, video=not args.images), use_videos=not args.images,
    )
    n_init = world.layout.n_initial_states
    summary = {"episodes": {}, "failed": {}, "steps": {}, "seed": args.seed,
               "grasp_aim_range_m": args.grasp_aim, "action_noise_m": args.action_noise,
               "rotation_noise_rad": args.rotation_noise, "start_spread": args.start_spread,
               "corn_grasp_yaw_rad": args.corn_grasp_yaw, "grasp_aims_m": {},
               "takeover": {"bundle": args.takeover, "after_steps": args.lead_steps, "led_steps": {},
                            "policy_done": {}} if ctx is not None else None}
    t0 = time.time()
    for task in args.task_list:
        instruction = instruction_of(task)
        saved = failed = policy_done = 0
        steps, aims, led = [], [], []
        episode = 0
        while saved < args.episodes_per_task:
            if episode >= 3 * args.episodes_per_task + policy_done:
                print(f"error: too many failed {task} demos ({failed})", file=sys.stderr)
                return 1
            init_index = episode % n_init
            seed = args.seed + episode // n_init
            episode += 1
            rng = np.random.default_rng([args.seed, SIM_TASKS.index(task), episode])
            if ctx is None:
                obs = world.reset(task, init_index, seed)
                if args.start is not None:
                    if not start_pose(world, args.start, rng)["converged"]:
                        failed += 1
                        continue
                    obs = world.observe(render=render)
            else:  # policy_lead resets the scene the same way
                lead = int(rng.integers(args.lead_steps[0], args.lead_steps[1] + 1))
                if policy_lead(ctx, task, init_index, seed, lead, int(rng.integers(2**31))):
                    policy_done += 1
                    continue
                obs = world.observe(render=True)
            expert, aim = episode_expert(args.grasp_aim, rng, args.corn_grasp_yaw)
            expert.reset(task)
            frames = []
            for _ in range(args.max_steps):
                action = expert.act(world)
                frames.append(frame_from(obs, action, instruction, render))
                obs = world.step(executed_action(action, args.action_noise, rng, args.rotation_noise))
                if expert.phase == "DONE":
                    break
            if not world.success(task):
                failed += 1
                continue
            for f in frames:
                ds.add_frame(f)
            ds.save_episode()
            saved += 1
            steps.append(len(frames))
            aims.append(aim)
            if ctx is not None:
                led.append(lead)
        summary["episodes"][task] = saved
        summary["failed"][task] = failed
        summary["steps"][task] = {"mean": float(np.mean(steps)), "max": int(np.max(steps))}
        summary["grasp_aims_m"][task] = aims
        if ctx is not None:
            summary["takeover"]["led_steps"][task] = led
            summary["takeover"]["policy_done"][task] = policy_done
        print(f"{task}: {saved} demos saved, {failed} failed, mean length {np.mean(steps):.1f} steps"
              + (f", {policy_done} finished by the policy before the takeover" if ctx is not None else ""), flush=True)
    ds.finalize()
    world.close()
    summary["seconds"] = round(time.time() - t0, 1)
    (out / "collect_summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
