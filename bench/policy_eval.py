"""Sim policy evaluation: from-scratch success, the islands table, the gate signal, decode latency.

Paper references: ρ_B and ρ_{A→B} (Sec. III-A, Eq. 1; protocol Sec. V-A), the representation gate
‖Δa‖ (Sec. III-E), inference cost (Sec. V-A).

    python bench/policy_eval.py scratch  --checkpoints checkpoints/sim --inits 8 --rollouts 3
    python bench/policy_eval.py islands  --checkpoints checkpoints/sim --inits 8 --rollouts 3
    python bench/policy_eval.py gate     --checkpoints checkpoints/sim --inits 8
    python bench/policy_eval.py latency  --checkpoints checkpoints/sim [--untrained]

Every sub-command writes JSON (``--out``) and prints a markdown table. Rollouts are the bare policy
(causeway_core.eval.protocol); seeds are rollout indices 0..R-1, initial states 0..I-1; the
flow/diffusion noise comes from torch's RNG seeded per rollout.

Gate: at every state along A's from-scratch trajectory (every ``--stride`` steps) the policy
decodes the chunk under ℓ_A and under ℓ_B with the SAME noise, and ‖Δa‖ = ‖mean_h a_B[h, :3] −
mean_h a_A[h, :3]‖ (m per step; the paper's "norm of the mean translational difference") is
recorded against the hand–object distance ‖p_TCP − p_{o_A}‖ (m).

Latency: wall time of one chunk decode (prepare + K steps + unnormalise) on this machine's CPU,
median of ``--repeats`` after warm-up; ``--untrained`` times freshly initialised nets of the ``gpu``
preset (latency does not depend on the weights) when no checkpoints exist.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

HEADS = ("parallel", "flow", "diffusion")
TASKS = ("button", "plate", "shelf", "corn")


def _actor(ckpt_root: Path, head: str, device: str):
    from causeway_core.policies.sim_vla.actor import SimVLAActor

    path = ckpt_root / head
    if not (path / "config.json").is_file():
        raise SystemExit(f"no checkpoint for head {head!r} at {path}; run `causeway train --head {head}` first")
    return SimVLAActor(path, device=device)


def _world():
    from sim_bridge.world import SimWorld

    return SimWorld(render=True)


def cmd_scratch(args) -> dict:
    from causeway_core.eval.protocol import ProtocolConfig, run_from_scratch

    cfg = ProtocolConfig(horizon_from_scratch=args.horizon)
    world = _world()
    out = {}
    for head in args.heads:
        actor = _actor(args.checkpoints, head, args.device)
        for task in args.tasks:
            wins = []
            for i, r in itertools.product(range(args.inits), range(args.rollouts)):
                torch.manual_seed(1000 * i + r)
                wins.append(run_from_scratch(world, actor, task, i, r, cfg).success)
            out.setdefault(head, {})[task] = {"success": float(np.mean(wins)), "n": len(wins)}
            print(f"[scratch] {head} {task}: {np.mean(wins):.2f} (n={len(wins)})", flush=True)
    print("\n| head | " + " | ".join(args.tasks) + " |\n|---|" + "---|" * len(args.tasks))
    for head, row in out.items():
        print(f"| {head} | " + " | ".join(f"{100 * row[t]['success']:.0f}%" for t in args.tasks) + " |")
    return out


def cmd_islands(args) -> dict:
    from causeway_core.eval.protocol import SWITCH_TIMINGS, ProtocolConfig, run_from_scratch, run_switch

    cfg = ProtocolConfig(horizon_from_scratch=args.horizon, horizon_after_switch=args.horizon, a_max_steps=args.horizon)
    world = _world()
    out = {}
    for head in args.heads:
        actor = _actor(args.checkpoints, head, args.device)
        scratch = {}
        for task in args.tasks:
            wins = []
            for i, r in itertools.product(range(args.inits), range(args.rollouts)):
                torch.manual_seed(1000 * i + r)
                wins.append(run_from_scratch(world, actor, task, i, r, cfg).success)
            scratch[task] = float(np.mean(wins))
        table = {}
        for a, b in itertools.permutations(args.tasks, 2):
            for timing in SWITCH_TIMINGS:
                wins, a_done = [], []
                for i, r in itertools.product(range(args.inits), range(args.rollouts)):
                    torch.manual_seed(1000 * i + r)
                    res = run_switch(world, actor, a, b, timing, i, r, cfg)
                    wins.append(res.success)
                    a_done.append(bool(res.a_completed))
                table[f"{a}->{b}@{timing}"] = {"success": float(np.mean(wins)), "a_completed": float(np.mean(a_done)),
                                               "n": len(wins)}
                print(f"[islands] {head} {a}->{b} @{timing}: {np.mean(wins):.2f} (ρ_B {scratch[b]:.2f})", flush=True)
        out[head] = {"scratch": scratch, "switch": table}
        print(f"\n{head}: | A→B | step 30 | step 60 | after A | ρ_B from scratch |\n|---|---|---|---|---|")
        for a, b in itertools.permutations(args.tasks, 2):
            cells = [f"{100 * table[f'{a}->{b}@{t}']['success']:.0f}%" for t in SWITCH_TIMINGS]
            print(f"| {a}→{b} | " + " | ".join(cells) + f" | {100 * scratch[b]:.0f}% |")
    return out


def cmd_gate(args) -> dict:
    from causeway_core.eval.protocol import instruction_of
    from causeway_core.tasks import load_task_library

    lib = load_task_library()
    world = _world()
    out = {}
    for head in args.heads:
        actor = _actor(args.checkpoints, head, args.device)
        samples = []
        for a in args.tasks:
            obj_a = lib[a].manipulated_object
            for i in range(args.inits):
                obs = world.reset(a, init_index=i, seed=0)
                queue: list = []
                for step in range(args.horizon):
                    if step % args.stride == 0:
                        seed = 7919 * i + step
                        with torch.random.fork_rng():
                            torch.manual_seed(seed)
                            ca = actor.act(obs, instruction_of(a))
                        p_obj = np.asarray(obs["objects"][obj_a][0])
                        dist = float(np.linalg.norm(np.asarray(obs["ee_position"]) - p_obj))
                        for b in args.tasks:
                            if b == a:
                                continue
                            with torch.random.fork_rng():
                                torch.manual_seed(seed)
                                cb = actor.act(obs, instruction_of(b))
                            da = float(np.linalg.norm(cb[:, :3].mean(0) - ca[:, :3].mean(0)))
                            samples.append({"a": a, "b": b, "init": i, "step": step, "hand_object_m": dist,
                                            "delta_a_m": da})
                    if not queue:
                        torch.manual_seed(1000 * i + step)
                        queue = list(actor.act(obs, instruction_of(a))[:8])
                    obs = world.step(queue.pop(0))
                    if world.success(a):
                        break
        bins = [0.0, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0]
        rows = []
        for lo, hi in zip(bins[:-1], bins[1:]):
            vals = [s["delta_a_m"] for s in samples if lo <= s["hand_object_m"] < hi]
            if vals:
                q = np.percentile(vals, [25, 50, 75])
                rows.append({"hand_object_m": [lo, hi], "n": len(vals), "p25": q[0], "median": q[1], "p75": q[2]})
        out[head] = {"samples": samples, "binned": rows}
        print(f"\n{head}: | hand–object (m) | n | median ‖Δa‖ (mm/step) | IQR |\n|---|---|---|---|")
        for r in rows:
            print(f"| {r['hand_object_m'][0]:.2f}–{r['hand_object_m'][1]:.2f} | {r['n']} | {1e3 * r['median']:.3f} | "
                  f"{1e3 * r['p25']:.3f}–{1e3 * r['p75']:.3f} |")
    return out


def _untrained_frozen(head: str):
    from lerobot.configs.types import FeatureType, PolicyFeature

    from causeway_core.policies.base import LeRobotUnnormalizer
    from causeway_core.policies.lerobot_generic import LeRobotChunkPolicy
    from causeway_core.policies.sim_vla import SimVLAConfig, SimVLAPolicy, make_sim_vla_pre_post_processors
    from causeway_core.policies.sim_vla.loading import sim_vla_batch
    from causeway_core.policies.train import PRESETS

    p = PRESETS["gpu"]
    inputs = {f"observation.images.{c}": PolicyFeature(FeatureType.VISUAL, (3, p.image_size, p.image_size))
              for c in ("front", "wrist")}
    inputs["observation.state"] = PolicyFeature(FeatureType.STATE, (8,))
    cfg = SimVLAConfig(head_type=head, input_features=inputs, output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
                       device="cpu", image_size=p.image_size, dim_model=p.dim_model, dim_action=p.dim_action,
                       n_heads=p.n_heads, n_context_layers=p.n_context_layers, n_decoder_layers=p.n_decoder_layers,
                       write_layer=p.write_layer)
    stats = {"observation.state": {"mean": torch.zeros(8), "std": torch.ones(8)},
             "action": {"mean": torch.zeros(7), "std": torch.ones(7)}}
    policy = SimVLAPolicy(cfg)
    pre, post = make_sim_vla_pre_post_processors(cfg, stats)
    return LeRobotChunkPolicy(policy, policy.write_site(), policy.hidden_dim, policy.num_decoding_steps,
                              unnormalizer=LeRobotUnnormalizer.from_postprocessor(post), chunk_length=cfg.chunk_size,
                              preprocess=lambda o, ell: sim_vla_batch(policy, pre, o, ell))


def cmd_latency(args) -> dict:
    from causeway_core.policies.sim_vla.loading import frozen_sim_vla

    torch.set_num_threads(args.threads)
    out = {}
    for head in args.heads:
        fp = _untrained_frozen(head) if args.untrained else frozen_sim_vla(args.checkpoints / head)
        size = fp.policy.config.image_size
        obs = {"observation.images.front": torch.rand(3, 224, 224), "observation.images.wrist": torch.rand(3, 224, 224),
               "observation.state": torch.zeros(int(fp.policy.config.robot_state_feature.shape[0]))}
        for _ in range(2):
            fp.decode(obs, "press the button")
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            fp.decode(obs, "press the button")
            times.append(time.perf_counter() - t)
        n_params = sum(p.numel() for p in fp.root.parameters())
        out[head] = {"median_ms": 1e3 * statistics.median(times), "min_ms": 1e3 * min(times), "K": fp.num_decoding_steps,
                     "params": n_params, "image_size": size, "threads": args.threads, "untrained": bool(args.untrained)}
        print(f"[latency] {head}: median {out[head]['median_ms']:.1f} ms / chunk (K={fp.num_decoding_steps}, "
              f"{n_params} params, {args.threads} CPU threads)", flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=("scratch", "islands", "gate", "latency"))
    p.add_argument("--checkpoints", type=Path, default=Path("checkpoints/sim"))
    p.add_argument("--heads", default=",".join(HEADS))
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--inits", type=int, default=8)
    p.add_argument("--rollouts", type=int, default=3)
    p.add_argument("--horizon", type=int, default=200, help="policy steps (per phase)")
    p.add_argument("--stride", type=int, default=5, help="gate: probe every N steps")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--untrained", action="store_true", help="latency of fresh gpu-preset nets")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    args.heads = [h for h in args.heads.split(",") if h]
    args.tasks = [t for t in args.tasks.split(",") if t]
    for h in args.heads:
        if h not in HEADS:
            p.error(f"unknown head {h!r}")
    for t in args.tasks:
        if t not in TASKS:
            p.error(f"unknown task {t!r}")
    result = {"scratch": cmd_scratch, "islands": cmd_islands, "gate": cmd_gate, "latency": cmd_latency}[args.what](args)
    result_meta = {"argv": sys.argv if argv is None else argv, "result": result}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result_meta, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
