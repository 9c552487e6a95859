"""CPU decode latency per chunk of the sim heads, bare vs Causeway write engaged; checkpoint sizes
and training time (paper Sec. V-A "Inference cost").

Per head (``<bundles>/<head>``, loaded by :func:`causeway_core.bundle.load_bundle`, the policy
node's loader), on one real sim observation (SimWorld at ``--task``'s initial state 0, seed 0,
both cameras at cameras.yaml size; the policy resizes them itself):

* bare     = ``policy.decode(obs, ℓ)`` — what :meth:`CausewayController.plan` calls when the
             write is off (prefix, K decoding steps, unnormalise, finite check);
* Causeway = ``WriteEngine(policy).step(obs, ℓ, directions, gains)`` — what ``plan`` calls with
             the write on (prefix once, one graph-kept K-step decode with δ = 0, batched VJPs
             of the channel objectives, δ_t by Eq. 16, final K-step decode), with the channels
             of the PREPOINT/APPROACH phases (position, approach, roll; gains = the head's
             profile, roll at α_r^max) toward ``--toward``'s open-phase T*.

The two are timed alternately, chunk by chunk (bare, Causeway, bare, ...), so slow drifts of
the load on a shared machine hit both; ``--warmup`` pairs are dropped, then medians (and
p10/p90) over ``--chunks`` pairs; ratio = median Causeway / median bare of the same run, plus
the median of the per-pair ratios. ``torch.set_num_threads(--threads)``.

Sizes: ``model.safetensors`` bytes, the bundle folder's bytes, parameter count. Training: from
the bundle's ``training.json`` (device, steps × batch, train wall time, data load time).

    python bench/policy_latency.py --chunks 30 --out docs/results/policies/latency_cpu.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import statistics
import sys
import time
from pathlib import Path

from causeway_core.paths import REPO_ROOT

WRITE_CHANNELS = ("position", "approach", "roll")  # active in PREPOINT and APPROACH (schedule.py)


def percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def training_summary(bundle: Path) -> dict:
    meta_path = bundle / "training.json"
    if not meta_path.is_file():
        return {"note": f"{meta_path} missing"}
    return _summary(json.loads(meta_path.read_text()))


def _summary(m: dict) -> dict:
    """The training record's key figures; for a weight average (``causeway average``), each part's."""
    if "averaged" in m:
        return {"command": m["command"], "averaged": [_summary(p["training"] or {}) for p in m["averaged"]]}
    keys = ("device", "steps", "batch_size", "train_wall_s", "data_load_s", "parameters", "seed",
            "dataset_sha256", "final_loss_mean_last100", "command")
    return {k: m.get(k) for k in keys}


def observation(task: str, toward: str, library, reentry):
    """(policy inputs, ℓ_task, channel directions toward ``toward``'s open-phase T*) at one sim state."""
    from causeway_core.eval.methods import object_positions
    from causeway_core.eval.rollout import robot_observation
    from causeway_core.geometry import channel_directions
    from causeway_core.observation import policy_inputs
    from causeway_core.state import OPEN_PHASE
    from sim_bridge.world import SimWorld

    world = SimWorld(render=True)
    wobs = world.reset(task, 0, 0, render=True)
    inputs = policy_inputs(robot_observation(wobs))
    p_star, R_star = reentry[toward].targets[OPEN_PHASE].world_pose(object_positions(world))
    d = channel_directions(p_star, R_star, wobs["ee_position"], wobs["ee_rotation"])
    return inputs, library[task].instruction, {"position": d.u_p, "approach": d.u_perp, "roll": d.u_roll}


def bench_head(head: str, bundle: Path, args, library, basin_config) -> dict:
    import torch

    from causeway_core.bundle import load_bundle
    from causeway_core.write.engine import WriteEngine

    t0 = time.perf_counter()
    b = load_bundle(bundle, library, basin_config, device="cpu")
    load_s = time.perf_counter() - t0
    policy, gp = b.policy, b.gains
    inputs, instruction, directions = observation(args.task, args.toward, library, b.reentry)
    gains = {"position": gp.position, "approach": gp.approach, "roll": gp.roll_max}
    engine = WriteEngine(policy)
    bare_s, cw_s, stages = [], [], {"prefix": [], "gradients": [], "final_decode": []}
    for i in range(args.warmup + args.chunks):
        t = time.perf_counter()
        with torch.no_grad():
            policy.decode(inputs, instruction)
        tb = time.perf_counter() - t
        t = time.perf_counter()
        res = engine.step(inputs, instruction, directions, gains)
        tc = time.perf_counter() - t
        if i >= args.warmup:
            bare_s.append(tb)
            cw_s.append(tc)
            for k in stages:
                stages[k].append(res.timings_s[k])
    ms = lambda xs: round(1e3 * statistics.median(xs), 2)  # noqa: E731
    model = bundle / "model.safetensors"
    return {
        "bundle": str(bundle.relative_to(REPO_ROOT) if bundle.is_relative_to(REPO_ROOT) else bundle),
        "K": policy.num_decoding_steps, "H": policy.chunk_length, "D": policy.hidden_dim,
        "write_site": list(policy.write_site.layer_paths),
        "gain_profile": b.gain_profile, "gains": gains,
        "bundle_load_s": round(load_s, 2),
        "bare_ms": {"median": ms(bare_s), "p10": round(1e3 * percentile(bare_s, 0.1), 2),
                    "p90": round(1e3 * percentile(bare_s, 0.9), 2)},
        "causeway_ms": {"median": ms(cw_s), "p10": round(1e3 * percentile(cw_s, 0.1), 2),
                        "p90": round(1e3 * percentile(cw_s, 0.9), 2)},
        "ratio_of_medians": round(statistics.median(cw_s) / statistics.median(bare_s), 3),
        "median_paired_ratio": round(statistics.median(c / b_ for c, b_ in zip(cw_s, bare_s)), 3),
        "causeway_stage_ms_median": {k: ms(v) for k, v in stages.items()},
        "parameters": int(sum(p.numel() for p in policy.root.parameters())),
        "model_safetensors_bytes": model.stat().st_size if model.is_file() else None,
        "bundle_bytes": folder_bytes(bundle),
        "training": training_summary(bundle),
    }


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="bench/policy_latency.py", description=__doc__.splitlines()[0])
    ap.add_argument("--heads", default="parallel,flow,diffusion")
    ap.add_argument("--bundles", type=Path, default=REPO_ROOT / "checkpoints" / "sim")
    ap.add_argument("--chunks", type=int, default=30, help="timed (bare, Causeway) pairs per head")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    ap.add_argument("--task", default="plate", help="scene and instruction of the observation")
    ap.add_argument("--toward", default="button", help="task whose open-phase T* the write steers to")
    ap.add_argument("--out", type=Path, default=None, help="JSON file for the figures")
    args = ap.parse_args(argv)
    if args.chunks < 1 or args.warmup < 0 or args.threads < 1:
        raise SystemExit("--chunks and --threads must be >= 1, --warmup >= 0")

    import torch

    from causeway_core.config import load_basin_config
    from causeway_core.tasks import load_task_library

    torch.set_num_threads(args.threads)
    library, basin_config = load_task_library(), load_basin_config()
    for name in (args.task, args.toward):
        if name not in library:
            raise SystemExit(f"unknown task {name!r}; known {list(library)}")
    load_before = os.getloadavg()
    heads = {}
    for head in [h for h in args.heads.split(",") if h]:
        bundle = (args.bundles / head).resolve()
        if not (bundle / "model.safetensors").is_file():
            raise SystemExit(f"{bundle}: no model.safetensors (not a trained bundle)")
        heads[head] = bench_head(head, bundle, args, library, basin_config)
        h = heads[head]
        print(f"[latency] {head}: bare {h['bare_ms']['median']} ms, Causeway {h['causeway_ms']['median']} ms, "
              f"x{h['ratio_of_medians']}", flush=True)
    result = {
        "measured": datetime.datetime.now().isoformat(timespec="seconds"),
        "command": "python bench/policy_latency.py " + " ".join(shlex.quote(a) for a in argv),
        "host": {"cpu": cpu_model(), "cpu_count": os.cpu_count(), "torch": torch.__version__,
                 "torch_threads": torch.get_num_threads(),
                 "loadavg_1min_before_after": [round(load_before[0], 2), round(os.getloadavg()[0], 2)]},
        "observation": f"SimWorld reset({args.task!r}, init 0, seed 0); instruction ℓ_{args.task}; "
                       f"write channels {list(WRITE_CHANNELS)} toward {args.toward!r} open-phase T*",
        "chunks": args.chunks, "warmup": args.warmup,
        "heads": heads,
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
