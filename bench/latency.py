"""Per-chunk latency and peak memory: bare decode vs Causeway write (paper Sec. V-A "Inference cost").

``causeway bench latency --policy pi05`` → ``main(["--policy", "pi05", ...])``.

pi05 (default, GPU): LeRobot's PI05Policy with the real architecture (gemma_2b VLM + gemma_300m
expert + SigLIP, random weights), bf16, two 224² cameras, 200 language tokens (LeRobot pads to
tokenizer_max_length), K = 10, chunk 50, write at expert layer 15, all four channels' directions
from one graph-kept decode, δ_t composed from position+approach+roll (Eq. 16 keeps the gripper
channel for release), final decode from the shifted representation.

Bare = LeRobot's own ``predict_action_chunk`` (the unmodified policy). Causeway = prefix once
(no grad) + gradient pass + batched VJPs + final decode reusing the prefix KV cache. Both eager,
same attention implementation (LeRobot forces "eager"). Medians over ``--chunks`` after
``--warmup``; peak memory per side from ``torch.cuda.max_memory_allocated`` after a reset.

``--size tiny`` builds the tiny real-class configs (CPU mode); ``--policy act`` the tiny ACT.
``--compile`` (with ``--vjp per_channel``) torch.compiles the per-layer blocks of both sides first
(:func:`compile_blocks`).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from typing import Callable

import numpy as np
import torch

os.environ.setdefault("HF_HUB_OFFLINE", "1")

DIRECTIONS = {
    "position": np.array([0.6, -0.8, 0.0]),
    "approach": np.array([0.0, 0.0, 1.0]),
    "roll": np.array([1.0, 0.0, 0.0]),
}
RETURN_GAINS = {"position": 1.0, "approach": 0.5, "roll": 0.25}
ALL_CHANNELS = ("position", "approach", "roll", "gripper")


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def build_pi05(size: str, device: str, dtype: str, layer: int):
    from causeway_core.policies.lerobot_pi05 import PI05FrozenPolicy
    from causeway_core.policies.tiny import TinyPI05Spec, build_tiny_pi05

    if size == "tiny":
        spec = TinyPI05Spec(chunk_size=50, num_steps=10, tokenizer_max_length=48)
        policy = build_tiny_pi05(spec, dtype=dtype, device=device)
        layer = min(layer, spec.depth - 1)
        cams, res, n_tok = spec.cameras, spec.image_size, spec.tokenizer_max_length
    else:
        from lerobot.configs import FeatureType, PolicyFeature
        from lerobot.policies.pi05.configuration_pi05 import PI05Config
        from lerobot.policies.pi05.modeling_pi05 import PI05Policy

        cams, res, n_tok = ("observation.images.front", "observation.images.wrist"), 224, 200
        feats = {k: PolicyFeature(type=FeatureType.VISUAL, shape=(3, res, res)) for k in cams}
        feats["observation.state"] = PolicyFeature(type=FeatureType.STATE, shape=(8,))
        config = PI05Config(input_features=feats,
                            output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(7,))},
                            chunk_size=50, n_action_steps=50, num_inference_steps=10, dtype=dtype, device=device)
        torch.manual_seed(0)
        with torch.device(device):  # random init directly on the device (timing does not depend on weights)
            policy = PI05Policy(config)
        policy.eval()
    adapter = PI05FrozenPolicy(policy, layers=(layer,))
    g = torch.Generator().manual_seed(0)
    obs = {k: torch.rand(1, 3, res, res, generator=g).to(device) for k in cams}
    obs["observation.language.tokens"] = torch.randint(0, 250_000, (1, n_tok), generator=g).to(device)
    mask = torch.zeros(1, n_tok, dtype=torch.bool)
    mask[:, : min(48, n_tok)] = True  # a realistic prompt, right-padded to the tokenizer length
    obs["observation.language.attention_mask"] = mask.to(device)
    bare = lambda: policy.predict_action_chunk(obs)  # noqa: E731  LeRobot's unmodified path
    return adapter, obs, bare, f"pi05/{size} layer {layer} dtype {dtype}"


def build_act(device: str):
    from causeway_core.policies.lerobot_act import ACTFrozenPolicy
    from causeway_core.policies.tiny import build_tiny_act

    policy = build_tiny_act(chunk_size=50, device=device)
    adapter = ACTFrozenPolicy(policy)
    g = torch.Generator().manual_seed(0)
    obs = {"observation.images.front": torch.rand(1, 3, 32, 32, generator=g).to(device),
           "observation.state": torch.randn(1, 8, generator=g).to(device)}
    return adapter, obs, (lambda: policy.predict_action_chunk(obs)), "act/tiny (K=1)"


def compile_blocks(adapter) -> int:
    """``--compile``: torch.compile (inductor, static shapes) the per-layer blocks of the whole
    network — every SigLIP encoder layer, and the MLP and both RMSNorms of every Gemma layer of the
    VLM and of the action expert. Applied once to the shared model, so bare and Causeway run the same
    compiled kernels. The layers' own ``forward`` (attention with the KV cache, the write hook at
    the site layer) stays eager; the CUDA graphs of ``--modes graphs`` then capture the compiled
    kernels. Compiled backward kernels take no vmapped (batched) gradients, so ``--compile`` needs
    ``--vjp per_channel``. Returns the number of compiled blocks."""
    import torch._functorch.config as functorch_config

    functorch_config.donated_buffer = False  # the per-channel VJPs backward the graph more than once
    torch._dynamo.config.cache_size_limit = 512  # one entry per (block, grad mode, shape): ~100 in all
    torch._dynamo.config.accumulated_cache_size_limit = 4096
    pwe = adapter.model.paligemma_with_expert
    n = 0
    for layer in pwe.paligemma.model.vision_tower.vision_model.encoder.layers:
        layer.forward = torch.compile(layer.forward, dynamic=False)
        n += 1
    for layers in (pwe.paligemma.model.language_model.layers, pwe.gemma_expert.model.layers):
        for layer in layers:
            for name in ("mlp", "input_layernorm", "post_attention_layernorm"):
                block = getattr(layer, name)
                block.forward = torch.compile(block.forward, dynamic=False)
                n += 1
    return n


def time_loop(fn: Callable[[], object], device: torch.device, n: int, warmup: int,
              reset_peak: bool = True) -> tuple[list[float], int]:
    for _ in range(warmup):
        fn()
    _sync(device)
    if device.type == "cuda" and reset_peak:
        torch.cuda.reset_peak_memory_stats(device)
    times = []
    for _ in range(n):
        _sync(device)
        t0 = time.perf_counter()
        fn()
        _sync(device)
        times.append(time.perf_counter() - t0)
    peak = torch.cuda.max_memory_allocated(device) if device.type == "cuda" else -1
    return times, peak


def graphed_sides(adapter, engine, obs, device, chunks: int, warmup: int):
    """Both sides captured as one CUDA graph each (causeway_core.write.cuda_graph): bare = prefix +
    K-step decode; Causeway = prefix + graph-kept decode + batched VJPs + δ_t + final decode. Per
    chunk, outside the graph on both sides: fresh noise, replay, and the output checks (bare:
    finite chunk; Causeway: check_written reads the gradient norms on the host). Two more graphs
    time the prefix alone (P) and the written step with its backward removed (prefix + a δ = 0
    decode + a decode with a fixed unit δ, P + 2E): the floor of any step that follows Eq. 7."""
    from causeway_core.policies.base import check_finite_chunk
    from causeway_core.write.cuda_graph import CapturedChunk
    from causeway_core.write.engine import check_written
    from causeway_core.write.objectives import objective_weights

    model = adapter.model
    batch = adapter.build_batch(obs, None)
    shape = (1, model.config.chunk_size, model.config.max_action_dim)
    weights = torch.as_tensor(objective_weights(ALL_CHANNELS, DIRECTIONS), dtype=torch.float32, device=device)
    gains = torch.tensor([RETURN_GAINS.get(c, 0.0) for c in ALL_CHANNELS], dtype=torch.float32, device=device)
    inputs = {**batch, "noise": model.sample_noise(shape, device)}

    def bare_fn(noise, **b):
        with torch.no_grad():
            return adapter.unnormalize(adapter.decode_from(adapter.context_from_batch(b, noise)).float())

    def written_fn(noise, weights, gains, **b):
        return engine.written_chunk(adapter.context_from_batch(b, noise), weights, gains)

    def prefix_fn(noise, **b):  # the shared prefix alone: bare − prefix = the K-step decode
        masks, cache = adapter.context_from_batch(b, noise).prefix
        return [masks] + [t for layer in cache.layers for t in (layer.keys, layer.values)]

    def two_decodes_fn(noise, delta, **b):  # the written step with its backward removed: P + 2E
        ctx = adapter.context_from_batch(b, noise)
        with torch.no_grad():
            first = adapter.decode_from(ctx)
        return first, engine.shifted_chunk(ctx, delta)

    delta = torch.nn.functional.normalize(torch.randn(engine.hidden_dim, generator=torch.Generator().manual_seed(0)),
                                          dim=0).to(device)

    out = {}
    for side in ("prefix", "bare", "two_decodes", "causeway"):
        torch.cuda.empty_cache()
        torch.cuda.reset_peak_memory_stats(device)
        t0 = time.perf_counter()
        if side == "prefix":
            graph = CapturedChunk(prefix_fn, inputs)
            step = lambda: graph.replay(noise=model.sample_noise(shape, device))  # noqa: E731
            eager = prefix_fn(**inputs)[-1]
            replayed = graph.replay(noise=inputs["noise"])[-1].clone()
        elif side == "two_decodes":
            graph = CapturedChunk(two_decodes_fn, {**inputs, "delta": delta})
            step = lambda: check_finite_chunk(graph.replay(noise=model.sample_noise(shape, device))[1])  # noqa: E731
            eager = two_decodes_fn(**inputs, delta=delta)[1]
            replayed = graph.replay(noise=inputs["noise"])[1].clone()
        elif side == "bare":
            graph = CapturedChunk(bare_fn, inputs)
            step = lambda: check_finite_chunk(graph.replay(noise=model.sample_noise(shape, device)))  # noqa: E731
            eager = bare_fn(**inputs)
            replayed = graph.replay(noise=inputs["noise"]).clone()
        else:
            graph = CapturedChunk(written_fn, {**inputs, "weights": weights, "gains": gains})
            step = lambda: check_written(graph.replay(noise=model.sample_noise(shape, device)), ALL_CHANNELS)  # noqa: E731
            eager = written_fn(**inputs, weights=weights, gains=gains)["chunk"]
            replayed = graph.replay(noise=inputs["noise"])["chunk"].clone()
        _sync(device)
        capture_s = time.perf_counter() - t0
        times, _ = time_loop(step, device, chunks, warmup, reset_peak=False)
        out[side] = {"times": times, "peak": torch.cuda.max_memory_allocated(device), "capture_s": capture_s,
                     "replay_vs_eager_max_abs": float((replayed - eager).abs().max())}
        del graph, step, eager, replayed
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="causeway bench latency", description=__doc__.splitlines()[0])
    ap.add_argument("--policy", choices=("pi05", "act"), default="pi05")
    ap.add_argument("--size", choices=("full", "tiny"), default=None, help="pi05 size (default: full on CUDA, tiny on CPU)")
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--dtype", choices=("bfloat16", "float32"), default=None)
    ap.add_argument("--layer", type=int, default=15)
    ap.add_argument("--chunks", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--vjp", choices=("batched", "per_channel"), default="batched")
    ap.add_argument("--modes", default="eager",
                    help="comma-separated: eager (LeRobot's predict_action_chunk vs WriteEngine), "
                         "graphs (both sides one CUDA graph each; pi05 on CUDA only)")
    ap.add_argument("--compile", action="store_true",
                    help="torch.compile the network's per-layer blocks first (both sides; compile_blocks)")
    ap.add_argument("--json", default=None, help="write the figures here")
    args = ap.parse_args(argv)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if set(modes) - {"eager", "graphs"}:
        ap.error(f"unknown mode(s) in {args.modes!r}")

    from causeway_core.write.engine import WriteEngine, WriteEngineConfig

    device = torch.device(args.device)
    size = args.size or ("full" if device.type == "cuda" else "tiny")
    dtype = args.dtype or ("bfloat16" if device.type == "cuda" else "float32")
    if args.compile and args.vjp != "per_channel":
        ap.error("--compile needs --vjp per_channel (inductor's backward kernels cannot take vmapped gradients)")
    if "graphs" in modes and (device.type != "cuda" or args.policy != "pi05"):
        ap.error("--modes graphs needs --policy pi05 on a CUDA device")
    if device.type == "cuda":
        torch.backends.cuda.matmul.allow_tf32 = True
    t_build = time.perf_counter()
    if args.policy == "pi05":
        adapter, obs, bare, label = build_pi05(size, args.device, dtype, args.layer)
    else:
        adapter, obs, bare, label = build_act(args.device)
    build_s = time.perf_counter() - t_build
    compiled = compile_blocks(adapter) if args.compile else 0
    engine = WriteEngine(adapter, WriteEngineConfig(vjp=args.vjp))
    weights = torch.cuda.memory_allocated(device) if device.type == "cuda" else -1
    med = lambda xs: statistics.median(xs) * 1e3  # noqa: E731  ms
    gib = lambda b: round(b / 2**30, 3) if b >= 0 else None  # noqa: E731
    result = {
        "policy": label,
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else f"cpu ({torch.get_num_threads()} threads)",
        "torch": torch.__version__,
        "chunks": args.chunks,
        "warmup": args.warmup,
        "K": adapter.num_decoding_steps,
        "H": adapter.chunk_length,
        "vjp": args.vjp,
        "compiled_blocks": compiled,
        "build_s": round(build_s, 1),
        "weights_gib": gib(weights),
    }
    for mode in modes:
        if mode == "eager":
            bare_times, bare_peak, cw_times, cw_peak, stages = eager_sides(adapter, engine, obs, bare, device,
                                                                          args.chunks, args.warmup)
            extra = {"causeway_stage_ms_median": {k: round(med(v), 2) for k, v in stages.items()}}
        else:
            sides = graphed_sides(adapter, engine, obs, device, args.chunks, args.warmup)
            bare_times, bare_peak = sides["bare"]["times"], sides["bare"]["peak"]
            cw_times, cw_peak = sides["causeway"]["times"], sides["causeway"]["peak"]
            extra = {"prefix_ms_median": round(med(sides["prefix"]["times"]), 2),
                     "two_decodes_ms_median": round(med(sides["two_decodes"]["times"]), 2),
                     "two_decodes_ratio": round(med(sides["two_decodes"]["times"]) / med(bare_times), 3),
                     "capture_s": {k: round(v["capture_s"], 1) for k, v in sides.items()},
                     "replay_vs_eager_max_abs": {k: v["replay_vs_eager_max_abs"] for k, v in sides.items()}}
        result[mode] = {
            "bare_ms_median": round(med(bare_times), 2),
            "causeway_ms_median": round(med(cw_times), 2),
            "ratio": round(med(cw_times) / med(bare_times), 3),
            "bare_peak_gib": gib(bare_peak),
            "causeway_peak_gib": gib(cw_peak),
            "peak_overhead_gib": gib(cw_peak - bare_peak) if bare_peak >= 0 else None,
            **extra,
        }
        print(json.dumps({mode: result[mode]}), flush=True)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")
    return 0


def eager_sides(adapter, engine, obs, bare, device, chunks: int, warmup: int):
    """Bare = LeRobot's own predict_action_chunk; Causeway = WriteEngine's eager path with stage timings."""
    from causeway_core.write.composition import compose_delta

    stages: dict[str, list[float]] = {"prefix": [], "gradient_pass": [], "final_decode": []}

    def causeway():
        _sync(device)
        t0 = time.perf_counter()
        ctx = adapter.prepare(obs, None)
        _sync(device)
        t1 = time.perf_counter()
        units = engine.channel_gradients(ctx, ALL_CHANNELS, DIRECTIONS)[0]
        _sync(device)
        t2 = time.perf_counter()
        delta = compose_delta({c: units[c] for c in RETURN_GAINS}, RETURN_GAINS)
        engine.decode_with_delta(ctx, delta)
        _sync(device)
        t3 = time.perf_counter()
        stages["prefix"].append(t1 - t0)
        stages["gradient_pass"].append(t2 - t1)
        stages["final_decode"].append(t3 - t2)

    with torch.no_grad():
        bare_times, bare_peak = time_loop(bare, device, chunks, warmup)
    cw_times, cw_peak = time_loop(causeway, device, chunks, warmup)
    return bare_times, bare_peak, cw_times, cw_peak, {k: v[warmup:] for k, v in stages.items()}


if __name__ == "__main__":
    sys.exit(main())
