"""``causeway train --head {parallel,flow,diffusion}``: train a small sim VLA policy by imitation.

Trains :class:`causeway_core.policies.sim_vla.SimVLAPolicy` (paper Sec. V-A's three decoder families,
reproduced small) on a local LeRobotDataset v3 of sim demos (default ``data/sim_demos``), with
LeRobot's processors for normalisation, and writes a ``save_pretrained`` checkpoint plus the
pre/post-processors, the frozen instruction-embedding cache of the dataset's instructions, and
``TRAINING.md`` / ``training.json`` (command, dataset hash, seed, steps, wall time, final loss).

Configs: ``cpu-small`` (minutes on a laptop CPU, small widths and images) and ``gpu`` (the fuller
net, meant for a GPU machine). Training is the only source of behaviour: nothing is hand-set.

Fine-tuning: ``--init-from CHECKPOINT`` starts from a trained checkpoint of the same head and
preset instead of random weights, and keeps that checkpoint's normalisation stats (its network was
trained on them), so new demonstrations refine a policy rather than retrain it; ``--restat`` takes
the new frames' stats instead (demonstrations of states the old stats put tens of σ away, e.g. a
tilted hand where the old demos never tilted); ``--lr`` sets the peak learning rate of the
schedule (the preset's by default).

Weight averaging: ``--ema-decay D`` saves the exponential moving average of the weights instead of
the last ones (Diffusion Policy, Chi et al. 2023, evaluates its EMA weights), with the usual
warm-up ``min(D, (1 + step) / (10 + step))`` so early weights do not linger.

Offline: ``--instruction-embeddings`` preloads a cache written by InstructionEncoder.save (for a
machine without the encoder wheel); ``--frames`` trains on a FrameTable saved by
``--save-frames`` (for a machine without the dataset's decoders). Both record the original
dataset's hash.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch  # noqa: E402

from causeway_core.paths import REPO_ROOT  # noqa: E402


@dataclass(frozen=True)
class TrainPreset:
    """Model widths and optimisation of one ``--config``."""

    image_size: int
    dim_model: int
    dim_action: int
    n_heads: int
    n_context_layers: int
    n_decoder_layers: int
    write_layer: int
    steps: int
    batch_size: int
    lr: float
    warmup_steps: int
    shift_px: int


PRESETS = {
    "cpu-small": TrainPreset(image_size=32, dim_model=64, dim_action=64, n_heads=4, n_context_layers=1,
                             n_decoder_layers=2, write_layer=1, steps=300, batch_size=16, lr=5e-4,
                             warmup_steps=20, shift_px=2),
    "gpu": TrainPreset(image_size=80, dim_model=128, dim_action=128, n_heads=4, n_context_layers=2,
                       n_decoder_layers=4, write_layer=2, steps=12000, batch_size=128, lr=3e-4,
                       warmup_steps=500, shift_px=4),
}
CHUNK_SIZE = 16  # H, same for every head
ACTION_NORMALIZATIONS = ("mean_std", "min_max")
N_ACTION_STEPS = 8  # executed per inference at 10 Hz


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="causeway train", description=__doc__.split("\n\n")[0])
    p.add_argument("--head", required=True, choices=("parallel", "flow", "diffusion"))
    p.add_argument("--dataset", default=str(REPO_ROOT / "data" / "sim_demos"), help="LeRobotDataset root")
    p.add_argument("--frames", nargs="+", default=None,
                   help="train on saved FrameTable(s) instead of --dataset (several: concatenated in order)")
    p.add_argument("--save-frames", default=None, help="also save the decoded FrameTable here")
    p.add_argument("--instruction-embeddings", default=None, help="preload a frozen-encoder cache (JSON)")
    p.add_argument("--config", default="cpu-small", choices=sorted(PRESETS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto", help="auto | cpu | cuda[:i]")
    p.add_argument("--steps", type=int, default=None, help="override the preset's step count")
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--output", default=None, help="checkpoint dir (default checkpoints/sim/<head>)")
    p.add_argument("--num-workers", type=int, default=0, help="dataset decoding workers")
    p.add_argument("--log-every", type=int, default=100)
    p.add_argument("--time-budget-s", type=float, default=None,
                   help="wall-clock budget (data loading included): fewer steps if the rate of steps "
                        "50-300 needs it (runs of at most 300 steps are not cut)")
    p.add_argument("--init-from", default=None,
                   help="fine-tune this trained checkpoint (same head and --config; its normalisation is kept)")
    p.add_argument("--restat", action="store_true",
                   help="with --init-from: normalise with these frames' stats instead of the checkpoint's "
                        "(demonstrations that cover states the checkpoint's stats call tens of sigma away)")
    p.add_argument("--lr", type=float, default=None, help="peak learning rate (default: the preset's)")
    p.add_argument("--action-normalization", choices=ACTION_NORMALIZATIONS, default=None,
                   help="how actions are normalised for the network (default: the --init-from checkpoint's, "
                        "else mean_std); min_max maps the demos' range to [-1, 1], and a diffusion head then "
                        "clips each DDIM step's x0 estimate to it")
    p.add_argument("--ema-decay", type=float, default=0.0,
                   help="save the exponential moving average of the weights with this decay (0: the last weights)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default 1 on CPU: oversubscribed shared cores train ~10x slower)")
    return p.parse_args(argv)


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(name)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"--device {name}: CUDA is not available on this machine")
    return dev


def build_policy(head: str, preset: TrainPreset, table, device: torch.device, stats=None,
                 action_normalization: str = "mean_std"):
    from lerobot.configs import NormalizationMode
    from lerobot.configs.types import FeatureType, PolicyFeature

    from causeway_core.policies.sim_vla import SimVLAConfig, SimVLAPolicy, make_sim_vla_pre_post_processors

    inputs = {k: PolicyFeature(FeatureType.VISUAL, (3, preset.image_size, preset.image_size)) for k in table.images}
    inputs["observation.state"] = PolicyFeature(FeatureType.STATE, (int(table.state.shape[1]),))
    outputs = {"action": PolicyFeature(FeatureType.ACTION, (7,))}
    cfg = SimVLAConfig(
        head_type=head, input_features=inputs, output_features=outputs, device=str(device),
        chunk_size=CHUNK_SIZE, n_action_steps=N_ACTION_STEPS, image_size=preset.image_size,
        dim_model=preset.dim_model, dim_action=preset.dim_action, n_heads=preset.n_heads,
        n_context_layers=preset.n_context_layers, n_decoder_layers=preset.n_decoder_layers,
        write_layer=preset.write_layer, optimizer_lr=preset.lr,
        normalization_mapping={"VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.MEAN_STD,
                               "ACTION": NormalizationMode(action_normalization.upper())},
    )
    policy = SimVLAPolicy(cfg).to(device)
    pre, post = make_sim_vla_pre_post_processors(cfg, table.stats if stats is None else stats)
    return policy, pre, post


def checkpoint_start(path: str | Path, head: str, preset: TrainPreset, table):
    """(state_dict, normalisation stats, action normalisation) of a trained checkpoint to fine-tune,
    checked against the run.

    The stats are read off the checkpoint's own NormalizerProcessorStep: the network maps inputs
    normalised by them, so fine-tuning on new demonstrations keeps them rather than the new table's.
    """
    from lerobot.configs import NormalizationMode

    from causeway_core.policies.sim_vla.loading import load_sim_vla

    loaded = load_sim_vla(path, "cpu")
    cfg = loaded.policy.config
    if cfg.head_type != head:
        raise SystemExit(f"--init-from {path} is a {cfg.head_type} head, not {head}")
    want = {"image_size": preset.image_size, "dim_model": preset.dim_model, "dim_action": preset.dim_action,
            "n_heads": preset.n_heads, "n_context_layers": preset.n_context_layers,
            "n_decoder_layers": preset.n_decoder_layers, "chunk_size": CHUNK_SIZE}
    wrong = {k: (getattr(cfg, k), v) for k, v in want.items() if getattr(cfg, k) != v}
    if wrong:
        raise SystemExit(f"--init-from {path} does not match this --config: {wrong} (checkpoint, preset)")
    if sorted(cfg.input_features) != sorted([*table.images, "observation.state"]):
        raise SystemExit(f"--init-from {path} takes {sorted(cfg.input_features)}, the frames hold "
                         f"{sorted([*table.images, 'observation.state'])}")
    normalizer = next(step for step in loaded.preprocessor.steps if hasattr(step, "stats") and step.stats)
    stats = {k: {s: torch.as_tensor(v, dtype=torch.float32).cpu() for s, v in normalizer.stats[k].items()}
             for k in ("observation.state", "action")}
    return loaded.policy.state_dict(), stats, NormalizationMode(cfg.normalization_mapping["ACTION"]).value.lower()


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    from causeway_core.policies.sim_vla.instruction_encoder import SHARED_INSTRUCTION_ENCODER
    from causeway_core.policies.sim_vla.training_data import FrameTable, load_frame_table

    preset = PRESETS[args.config]
    steps = args.steps if args.steps is not None else preset.steps
    batch_size = args.batch_size or preset.batch_size
    if steps < 1 or batch_size < 1:
        raise SystemExit("--steps and --batch-size must be positive")
    lr = args.lr if args.lr is not None else preset.lr
    if lr <= 0:
        raise SystemExit("--lr must be positive")
    if not 0.0 <= args.ema_decay < 1.0:
        raise SystemExit("--ema-decay must be in [0, 1)")
    device = resolve_device(args.device)
    if args.threads is not None or device.type == "cpu":
        torch.set_num_threads(args.threads or 1)
    torch.manual_seed(args.seed)
    out_dir = Path(args.output or REPO_ROOT / "checkpoints" / "sim" / args.head)

    t0 = time.time()
    if args.frames:
        parts = [FrameTable.load(f) for f in args.frames]
        table = FrameTable.concat(parts)
        dataset_desc = " + ".join(f"FrameTable {f} of dataset sha256 {t.source_hash} ({t.num_episodes} episodes)"
                                  for f, t in zip(args.frames, parts))
    else:
        table = load_frame_table(args.dataset, preset.image_size, num_workers=args.num_workers)
        dataset_desc = f"LeRobotDataset {args.dataset}"
        if args.save_frames:
            table.save(args.save_frames)
    if table.images[next(iter(table.images))].shape[-1] != preset.image_size:
        raise SystemExit(f"frame table image size does not match --config {args.config} ({preset.image_size} px)")
    load_s = time.time() - t0
    if device.type == "cuda":
        table = table.to(device)  # gather batches on the GPU: no host copies per step
    if args.instruction_embeddings:
        SHARED_INSTRUCTION_ENCODER.load(args.instruction_embeddings)
    SHARED_INSTRUCTION_ENCODER.encode(table.tasks)  # all dataset instructions (fails clearly if unencodable)

    start_weights, stats, start_normalization = (checkpoint_start(args.init_from, args.head, preset, table)
                                                 if args.init_from else (None, table.stats, "mean_std"))
    if args.restat:
        if not args.init_from:
            raise SystemExit("--restat goes with --init-from (a run from scratch uses its frames' stats anyway)")
        stats = table.stats
    action_normalization = args.action_normalization or start_normalization
    policy, pre, post = build_policy(args.head, preset, table, device, stats, action_normalization)
    if start_weights is not None:
        policy.load_state_dict(start_weights)
    n_params = sum(p.numel() for p in policy.parameters())
    opt = torch.optim.AdamW(policy.parameters(), lr=lr, weight_decay=policy.config.optimizer_weight_decay,
                            fused=device.type == "cuda")

    weights = [v for v in policy.state_dict().values() if v.is_floating_point()]  # share the parameters' storage
    ema = [w.detach().clone() for w in weights] if args.ema_decay else None

    def lr_at(step: int) -> float:
        if step < preset.warmup_steps:
            return lr * (step + 1) / preset.warmup_steps
        frac = (step - preset.warmup_steps) / max(1, steps - preset.warmup_steps)
        return lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * frac)))

    gen = torch.Generator().manual_seed(args.seed)
    print(f"[train] head={args.head} config={args.config} frames={len(table)} episodes={table.num_episodes} "
          f"tasks={table.tasks} params={n_params} device={device} (data {load_s:.1f}s)", flush=True)
    policy.train()
    t_train = time.time()
    recent: list[float] = []
    history = []
    budget_note = ""
    step = 0
    data_s = 0.0
    while step < steps:
        if step == 50:
            print(f"[train] first 50 steps: {time.time() - t_train:.1f} s, {data_s:.1f} s of it batch sampling",
                  flush=True)
            t_50 = time.time()
        if args.time_budget_s and step == 300:  # fit the run (and its LR schedule, still warming up) into
            # the budget, at the rate of steps 50-300: the first steps include CUDA start-up and ran ~2.5x
            # slower on the H100, which once cut a run to 40 % of its budget
            rate = 250 / max(time.time() - t_50, 1e-9)
            fit = 300 + int(max(0.0, args.time_budget_s - (time.time() - t0)) * rate)
            if fit < steps:
                budget_note = f"steps cut from {steps} to {fit} to fit --time-budget-s {args.time_budget_s:g}"
                print(f"[train] {budget_note} ({rate:.1f} steps/s)", flush=True)
                steps = fit
        for g in opt.param_groups:
            g["lr"] = lr_at(step)
        t_data = time.time()
        batch = pre(table.sample(batch_size, CHUNK_SIZE, gen, device, shift_px=preset.shift_px))
        data_s += time.time() - t_data
        loss, _ = policy.forward(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
        opt.step()
        if ema is not None:
            with torch.no_grad():
                torch._foreach_lerp_(ema, weights, 1.0 - min(args.ema_decay, (1 + step) / (10 + step)))
        recent.append(float(loss.detach()))
        recent = recent[-100:]
        if (step + 1) % args.log_every == 0 or step + 1 == steps:
            mean = sum(recent) / len(recent)
            history.append({"step": step + 1, "loss_mean_last100": mean})
            print(f"[train] step {step + 1}/{steps} loss {mean:.4f} ({time.time() - t_train:.0f}s)", flush=True)
        step += 1
    train_s = time.time() - t_train
    final_loss = sum(recent) / len(recent)

    if ema is not None:
        with torch.no_grad():
            torch._foreach_copy_(weights, ema)
    policy.eval()
    out_dir.mkdir(parents=True, exist_ok=True)
    policy.to("cpu")
    policy.config.device = "cpu"
    policy.save_pretrained(out_dir)
    pre_cpu, post_cpu = build_processors_cpu(policy.config, stats)
    pre_cpu.save_pretrained(out_dir)
    post_cpu.save_pretrained(out_dir)
    emb = type(SHARED_INSTRUCTION_ENCODER)()
    for t in table.tasks:
        emb._cache[t] = SHARED_INSTRUCTION_ENCODER.encode([t])[0]
    emb.save(out_dir / "instruction_embeddings.json")
    record = {
        "command": "causeway train " + " ".join(shlex.quote(a) for a in argv),
        "head": args.head,
        "config": args.config,
        "preset": preset.__dict__,
        "steps": steps,
        "steps_note": budget_note,
        "batch_size": batch_size,
        "seed": args.seed,
        "init_from": args.init_from,
        "restat": bool(args.restat),
        "lr": lr,
        "ema_decay": args.ema_decay,
        "action_normalization": action_normalization,
        "dataset": dataset_desc,
        "dataset_sha256": table.source_hash,
        "frames": len(table),
        "frames_with_images": table.num_observations,  # the samples' start frames (with_observation_stride)
        "episodes": table.num_episodes,
        "tasks": table.tasks,
        "state_names": list(table.features["observation.state"].get("names") or []),
        "camera_keys": sorted(table.images),
        "parameters": n_params,
        "device": str(device) + (f" ({torch.cuda.get_device_name(device)})" if device.type == "cuda" else ""),
        "data_load_s": round(load_s, 1),
        "train_wall_s": round(train_s, 1),
        "final_loss_mean_last100": final_loss,
        "loss_history": history,
        "torch": torch.__version__,
        "python": platform.python_version(),
        "checkpoint_bytes": sum(p.stat().st_size for p in out_dir.iterdir() if p.is_file()),
    }
    (out_dir / "training.json").write_text(json.dumps(record, indent=2))
    (out_dir / "TRAINING.md").write_text(_training_md(record))
    print(f"[train] wrote {out_dir} ({record['checkpoint_bytes'] / 1e6:.1f} MB), final loss {final_loss:.4f}, "
          f"{train_s:.0f}s", flush=True)
    return 0


def build_processors_cpu(config, stats):
    from causeway_core.policies.sim_vla import make_sim_vla_pre_post_processors

    return make_sim_vla_pre_post_processors(config, stats)


def _training_md(r: dict) -> str:
    return (
        f"# Sim VLA checkpoint: {r['head']} head\n\n"
        f"Produced by training only (imitation on the sim demos; no hand-set weights).\n\n"
        f"- command: `{r['command']}`\n- config: {r['config']} ({r['parameters']} parameters)\n"
        f"- dataset: {r['dataset']}\n- dataset sha256: `{r['dataset_sha256']}`\n"
        f"- frames / episodes: {r['frames']} / {r['episodes']}"
        + (f" ({r['frames_with_images']} frames with images)" if r["frames_with_images"] != r["frames"] else "")
        + f"; instructions: {r['tasks']}\n"
        f"- seed: {r['seed']}; steps: {r['steps']} × batch {r['batch_size']}; peak lr {r['lr']:g}"
        + (f"; weights: EMA, decay {r['ema_decay']:g}" if r.get("ema_decay") else "") + "\n"
        + (f"- fine-tuned from: {r['init_from']} ("
           + ("normalisation stats re-computed from these frames" if r.get("restat") else "its normalisation stats kept")
           + ")\n" if r["init_from"] else "")
        + f"- device: {r['device']}; torch {r['torch']}\n"
        f"- wall time: {r['train_wall_s']} s training (+ {r['data_load_s']} s data)\n"
        f"- final loss (mean of last 100 steps): {r['final_loss_mean_last100']:.5f}\n"
        f"- checkpoint size: {r['checkpoint_bytes'] / 1e6:.2f} MB\n"
    )


if __name__ == "__main__":
    sys.exit(main())
