"""Sec. III diagnostics in the sim: escape map + |F(s)|, gate curve per layer and the write site
chosen from data, gradient-write response at gated states, entry-basin tolerance sweep.

All are trial kinds of :class:`causeway_core.eval.trials.TrialSpec` (run on the same backends,
appended to the same kind of results file):

* ``escape`` (Sec. III-C, Fig. 3): run ℓ_A (bare) to probe step t; issue ℓ (bare) and roll out
  ``escape_horizon`` steps; *reached* = the TCP came within ``escape_reach_m`` of o_ℓ. The
  geometric F(s) (Eq. 3, :func:`causeway_core.state.executable_set`) at the probe state is
  recorded too. The report thresholds reach rates at ``escape_threshold`` for the behavioural
  |F(s)|.
* ``tolerance`` (Sec. III-B, Fig. 2): place the hand at B's open-phase T* perturbed in one
  component of ξ (position along R*'s x axis [m]; approach axis tilted about R*'s x axis [deg];
  roll about the approach axis ẑ*_w [rad], R' = Exp(θ ẑ*_w) R*; gripper closed [1] vs open [0]),
  then run ℓ_B bare; success of B.
* ``gate`` (Sec. III-E, Fig. 4; one trial per ordered pair (A, B) × probe step t × k × r): roll
  the bare policy out under ℓ_A to step t, seeded by (policy, A, k, r) only
  (:func:`gate_source_seed`), so all probe steps and all targets B of one (A, k, r) lie on ONE
  trajectory of A. At that observation:

  - ‖Δa‖ = ‖mean_h Δp(ℓ_B) − mean_h Δp(ℓ_A)‖ [m]: the paper's "norm of the mean translational
    difference between the two decoded action chunks" (unnormalised chunks, world frame), both
    decoded with the SAME fixed noise seed (:func:`gate_noise_seeds`), so it measures the
    instruction, not the sampler; the noise floor is the same quantity for ℓ_A under a second
    seed (exactly 0 for the parallel head, which has no noise);
  - per decoder layer L of the action stream (the write site's layer and its siblings,
    :func:`candidate_layers`): ‖Δh̄_L‖, the change of the mean action-token hidden state
    (mean over the N tokens and the K decoding steps) under the same swap, and its noise floor;
  - the gradient-write response at L (Sec. III-E "remains steerable", Fig. 4b): δ = α_p ĝ^p
    (position channel toward B's open-phase T*, α_p = the bundle's position gain) written at L
    alone through :class:`causeway_core.write.engine.WriteEngine`; the change of the decoded
    mean translation, its norm and its cosine with u^p;
  - the same for the CAA direction (unit instruction difference of h̄ at the configured site,
    :func:`causeway_core.baselines.caa_direction`) at the same magnitude α_p, same noise.

  Hand–object distance (:func:`hand_object_distance`): ‖p_TCP − p_{o_A}‖ [m] in the world frame
  (link_base), o_A = A's manipulated object (its frame origin, sim_bridge.scene: button cap top
  centre, bowl centre, corn centre). :func:`gate_curve` bins the trials by it (pooled over pairs,
  states, rollouts; median and IQR, as Fig. 4a); :func:`write_gate_curve` writes JSON, CSV and
  a PNG; :func:`choose_write_site` picks the write site from the same records.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from causeway_core.eval.trials import TrialSpec


# ----------------------------------------------------------------------------- trial lists
def escape_trials(label, config, library, pairs=None) -> list[TrialSpec]:
    d, p = config.diagnostics, config.protocol
    sources = sorted({a for a, _ in pairs}) if pairs else list(library)
    return [TrialSpec("escape", label, "bare", a, ell, str(t), k, r)
            for a in sources for t in d.escape_steps for ell in library
            for k in range(p.n_initial_states) for r in range(p.rollouts)]


def tolerance_trials(label, config, library) -> list[TrialSpec]:
    tol, p = config.diagnostics.tolerance, config.protocol
    sweeps = [("position", tol.position_m), ("approach", tol.approach_deg), ("roll", tol.roll_rad),
              ("gripper", (0.0, 1.0))]
    return [TrialSpec("tolerance", label, "bare", None, b, "placed", k, r, (("component", c), ("offset", float(v))))
            for b in library for c, values in sweeps for v in values
            for k in range(p.n_initial_states) for r in range(p.rollouts)]


def gate_trials(label, config, pairs) -> list[TrialSpec]:
    d, p = config.diagnostics, config.protocol
    return [TrialSpec("gate", label, "bare", a, b, str(t), k, r)
            for a, b in pairs for t in d.gate_steps for k in range(p.n_initial_states) for r in range(p.rollouts)]


# ----------------------------------------------------------------------------- helpers
def _run_source(spec: TrialSpec, ctx, steps: int, seed: int | None = None):
    """The Driver of a bare rollout of ℓ_A from (A, k, r) after ``steps`` steps (torch/numpy seeded
    by ``seed``, default the trial's own seed)."""
    from causeway_core.eval.rollout import start_bare

    driver = start_bare(spec, ctx, spec.source, seed=seed)
    for _ in range(steps):
        driver.step()
    return driver


def candidate_layers(policy) -> list[str]:
    """The write site's layer and its siblings in the same ModuleList (e.g. decoder blocks)."""
    path = policy.write_site.layer_paths[0]
    m = re.match(r"^(.*)\.(\d+)$", path)
    if m is None:
        return [path]
    parent = policy.root.get_submodule(m.group(1))
    return [f"{m.group(1)}.{i}" for i in range(len(parent))]


def _mean_translation(chunk: torch.Tensor) -> np.ndarray:
    c = chunk.detach().float().cpu().numpy()
    c = c[0] if c.ndim == 3 else c
    return c[:, :3].mean(axis=0)


# ----------------------------------------------------------------------------- trials
def run_escape(spec: TrialSpec, ctx) -> dict[str, Any]:
    from causeway_core.eval.rollout import robot_observation
    from causeway_core.state import executable_set

    t = int(spec.timing)
    # seeded by (policy, A, k, r) only, as the gate: every probed instruction of one (A, k, r) and
    # step t starts from the same state of one trajectory of A
    driver = _run_source(spec, ctx, t, seed=gate_source_seed(spec))
    controller = driver.controller
    world = ctx.world
    wobs = world.observe(render=False)
    ro = robot_observation(wobs)
    g = controller.gripper(ro)
    F = executable_set(ctx.reentry.basins, ctx.library, wobs["ee_position"], wobs["ee_rotation"], g, ro.object_positions)
    obj = ctx.library[spec.target].manipulated_object
    src_obj = ctx.library[spec.source].manipulated_object
    hand_object = float(np.linalg.norm(wobs["ee_position"] - ro.object_positions[src_obj]))
    controller.instruct(ctx.library[spec.target].instruction)
    driver.replan_now()
    best = float("inf")
    for _ in range(ctx.config.diagnostics.escape_horizon):
        wobs, _ = driver.step()
        best = min(best, float(np.linalg.norm(wobs["ee_position"] - wobs["objects"][obj][0])))
    return {"reached": best <= ctx.config.diagnostics.escape_reach_m, "min_distance_m": best,
            "executable_set": list(F), "hand_object_m": hand_object, "dev_untrained": bool(ctx.dev_untrained)}


def perturbed_target(p_star, R_star, component: str, offset: float):
    """(p, R) of the tolerance sweep (see module docstring for each component)."""
    from causeway_core.geometry import so3_exp

    p, R = np.array(p_star, float), np.array(R_star, float)
    if component == "position":
        return p + offset * R[:, 0], R
    if component == "approach":
        return p, so3_exp(np.radians(offset) * R[:, 0]) @ R
    if component == "roll":
        return p, so3_exp(offset * R[:, 2]) @ R
    if component == "gripper":
        return p, R
    raise ValueError(f"unknown tolerance component {component!r}")


def run_tolerance(spec: TrialSpec, ctx) -> dict[str, Any]:
    from causeway_core.eval.methods import build_controller, object_positions
    from causeway_core.eval.rollout import Driver, robot_observation, seed_everything
    from causeway_core.state import OPEN_PHASE, object_centric_state

    probe = spec.probe_dict()
    comp, off = str(probe["component"]), float(probe["offset"])
    seed_everything(spec.seed)
    world = ctx.world
    world.reset(spec.target, spec.init_index, spec.rollout, render=False)
    target = ctx.reentry[spec.target].targets[OPEN_PHASE]
    p_star, R_star = target.world_pose(object_positions(world))
    p, R = perturbed_target(p_star, R_star, comp, off)
    ik = ctx.kinematics.ik(p, R, world.arm_q())
    closure = float(off >= 0.5) if comp == "gripper" else target.gripper_closure
    world.set_joint_state(ik.q, closure)
    controller, _ = build_controller(ctx, "bare")
    ro = robot_observation(world.observe(render=False))
    controller.observe(ro)
    controller.joint_target(ro.joint_positions, np.r_[np.zeros(6), closure])
    controller.observe(ro)
    task = ctx.library[spec.target]
    pe, Re = ctx.kinematics.fk(ro.joint_positions)
    xi = object_centric_state(task, pe, Re, controller.gripper(ro), ro.object_positions)
    basin = ctx.reentry[spec.target].basin.contains(xi)
    controller.instruct(task.instruction)
    driver = Driver(ctx, controller)
    success, steps = world.success(spec.target), 0
    while steps < ctx.config.diagnostics.tolerance.horizon and not success:
        driver.step()
        steps += 1
        success = world.success(spec.target)
    return {"success": bool(success), "steps": steps, "ik_converged": bool(ik.converged),
            "in_basin": bool(basin.inside), "basin_failing": list(basin.failing),
            "dev_untrained": bool(ctx.dev_untrained)}


def _derived_seed(*parts: Any) -> int:
    payload = json.dumps(parts, separators=(",", ":"))
    return int(hashlib.sha256(payload.encode()).hexdigest()[:15], 16)


def gate_source_seed(spec: TrialSpec) -> int:
    """Seed of A's rollout in a gate trial: (policy, A, k, r) only — not B, not t — so the probe
    states of one (A, k, r) are points of one trajectory of A."""
    return _derived_seed("gate-source", spec.policy, spec.source, spec.init_index, spec.rollout)


def gate_noise_seeds(spec: TrialSpec) -> tuple[int, int]:
    """(measurement seed, noise-floor seed) of the decoding noise at the probe state; both
    independent of B, so ℓ_A, every ℓ_B and the write measurements at a state share one noise."""
    key = (spec.policy, spec.source, spec.init_index, spec.rollout, spec.timing)
    return _derived_seed("gate-noise", *key), _derived_seed("gate-noise-floor", *key)


@contextlib.contextmanager
def seeded_rng(seed: int, device: torch.device | str = "cpu"):
    """Global torch RNG seeded with ``seed`` inside, restored on exit (adapters draw their noise,
    or the seed they replay it from, in ``prepare``)."""
    device = torch.device(device)
    with torch.random.fork_rng(devices=[device] if device.type == "cuda" else []):
        torch.manual_seed(int(seed))
        yield


def hand_object_distance(ee_position, object_positions, library, task: str) -> tuple[str, float]:
    """(o_A, ‖p_TCP − p_{o_A}‖₂ in m): TCP to the frame origin of ``task``'s manipulated object,
    both in the world frame (link_base)."""
    obj = library[task].manipulated_object
    if obj not in object_positions:
        raise ValueError(f"no pose for {obj!r} (object of task {task!r}); have {sorted(object_positions)}")
    p = np.asarray(ee_position, dtype=float)
    o = np.asarray(object_positions[obj], dtype=float)
    if p.shape != (3,) or o.shape[-1] != 3:
        raise ValueError(f"positions must be 3-vectors, got {p.shape} and {o.shape}")
    return obj, float(np.linalg.norm(p - o[:3]))


def _site_policy(policy, path: str):
    """``policy`` with the write site moved to the single layer ``path`` (same tokens)."""
    from causeway_core.write.site import WriteSite

    site = policy.write_site
    single = copy.copy(policy)
    single.write_site = WriteSite(layer_paths=(path,), token_axis=site.token_axis,
                                  num_action_tokens=site.num_action_tokens)
    return single


def _decode_captured(policy, singles: dict, inputs, instruction: str, seed: int):
    """Bare decode with noise ``seed``: (mean translation (3,), mean action-token hidden state of
    every layer in ``singles``)."""
    from causeway_core.baselines import SiteMeanCapture

    with seeded_rng(seed, policy.device):
        c = policy.prepare(inputs, instruction)
    caps = [SiteMeanCapture(single) for single in singles.values()]
    with torch.no_grad(), contextlib.ExitStack() as stack:
        for cap in caps:
            stack.enter_context(cap)
        chunk = policy.unnormalize(policy.decode_from(c).float())
    return _mean_translation(chunk), [cap.mean() for cap in caps]


def _response(change: np.ndarray, u: np.ndarray) -> dict[str, float]:
    n = float(np.linalg.norm(change))
    return {"response_m": n, "alignment": float(change @ u / n) if n > 0 else 0.0}


def _caa_response(policy, inputs, ell_a: str, ell_b: str, seed: int, gain: float, u_p: np.ndarray) -> dict:
    """CAA at the configured site, magnitude ``gain``: decoded-motion change vs bare ℓ_B (same noise)."""
    from causeway_core.baselines import caa_direction
    from causeway_core.write.site import DeltaInjection

    with seeded_rng(seed, policy.device):
        ctx_b = policy.prepare(inputs, ell_b)
    with seeded_rng(seed, policy.device):
        ctx_a = policy.prepare(inputs, ell_a)
    delta = gain * caa_direction(policy, ctx_a, ctx_b)
    with torch.no_grad():
        bare = policy.unnormalize(policy.decode_from(ctx_b).float())
        with DeltaInjection(policy.site_modules(), policy.write_site, delta):
            written = policy.unnormalize(policy.decode_from(ctx_b).float())
    return _response(_mean_translation(written) - _mean_translation(bare), u_p)


def run_gate(spec: TrialSpec, ctx) -> dict[str, Any]:
    from causeway_core.eval.methods import object_positions
    from causeway_core.eval.rollout import robot_observation
    from causeway_core.geometry import channel_directions
    from causeway_core.observation import policy_inputs
    from causeway_core.state import OPEN_PHASE
    from causeway_core.write.engine import WriteEngine

    t = int(spec.timing)
    _run_source(spec, ctx, t, seed=gate_source_seed(spec))
    world, policy, lib = ctx.world, ctx.policy, ctx.library
    wobs = world.observe(render=True)
    ro = robot_observation(wobs)
    inputs = policy_inputs(ro)
    ell_a, ell_b = lib[spec.source].instruction, lib[spec.target].instruction
    obj, hand_object = hand_object_distance(wobs["ee_position"], ro.object_positions, lib, spec.source)
    seed, floor_seed = gate_noise_seeds(spec)

    # instruction effect on the action and on every candidate layer, same noise for ℓ_A and ℓ_B
    singles = {path: _site_policy(policy, path) for path in candidate_layers(policy)}
    mean_b, h_b = _decode_captured(policy, singles, inputs, ell_b, seed)
    mean_a, h_a = _decode_captured(policy, singles, inputs, ell_a, seed)
    mean_f, h_f = _decode_captured(policy, singles, inputs, ell_a, floor_seed)
    per_layer: dict[str, dict[str, Any]] = {
        path: {"delta_h": float((h_b[i] - h_a[i]).norm()), "delta_h_noise": float((h_f[i] - h_a[i]).norm())}
        for i, path in enumerate(singles)}

    # gradient-write response at each candidate layer, position channel toward B's open-phase T*
    p, R = wobs["ee_position"], wobs["ee_rotation"]
    p_star, R_star = ctx.reentry[spec.target].targets[OPEN_PHASE].world_pose(object_positions(world))
    u_p = channel_directions(p_star, R_star, p, R).u_p
    gain = float(ctx.gains.position)
    for path, single in singles.items():
        try:
            with seeded_rng(seed, policy.device):
                res = WriteEngine(single).step(inputs, ell_b, {"position": u_p}, {"position": gain})
            r = _response(_mean_translation(res.chunk) - _mean_translation(res.bare_chunk), u_p)
            per_layer[path]["write_response_m"], per_layer[path]["write_alignment"] = r["response_m"], r["alignment"]
        except (FloatingPointError, RuntimeError, ValueError) as exc:
            per_layer[path]["write_error"] = str(exc)
    try:
        caa = _caa_response(policy, inputs, ell_a, ell_b, seed, gain, u_p)
    except (FloatingPointError, RuntimeError, ValueError) as exc:
        caa = {"error": str(exc)}
    return {"delta_a_m": float(np.linalg.norm(mean_b - mean_a)), "noise_floor_m": float(np.linalg.norm(mean_f - mean_a)),
            "hand_object_m": hand_object, "object": obj, "held": wobs.get("held"),
            "ee_position": [float(v) for v in p], "distance_to_target_m": float(np.linalg.norm(p_star - p)),
            "layers": per_layer, "site": list(policy.write_site.layer_paths), "write_gain": gain,
            "noise_seeds": [seed, floor_seed], "caa": caa, "dev_untrained": bool(ctx.dev_untrained)}


def run_diagnostic_trial(spec: TrialSpec, ctx) -> dict[str, Any]:
    """Run a diagnostic trial; its record names the bundle, code and T* rule it ran (as the
    switch and scratch trials do), so ``causeway report`` can tell results of another head apart."""
    runners = {"escape": run_escape, "tolerance": run_tolerance, "gate": run_gate}
    if spec.kind not in runners:
        raise ValueError(f"no diagnostic for trial kind {spec.kind!r}")
    return {**runners[spec.kind](spec, ctx), **ctx.provenance}


# ----------------------------------------------------------------------------- gate curve
#: Bin edges of the hand–object distance [m] (last bin open-ended).
GATE_DISTANCE_EDGES_M = (0.0, 0.03, 0.06, 0.10, 0.15, 0.20, 0.30, 0.40, 0.60)


def _gate_records(records: list[dict], label: str) -> list[dict]:
    gate = [r for r in records if r["spec"]["kind"] == "gate" and r["spec"]["policy"] == label
            and "error" not in r["result"]]
    if not gate:
        raise ValueError(f"no finished gate trials for policy {label!r}")
    return gate


def _trajectory(r: dict) -> tuple:
    s = r["spec"]
    return s["source"], s["target"], s["init_index"], s["rollout"]


def relative_to_start(gate: list[dict], value) -> list[float]:
    """value(r) / value(step-0 record of the same (A, B, k, r)) per record, NaN without one (or
    with a zero start): "relative to the start of the approach" of Fig. 4a."""
    start = {_trajectory(r): value(r) for r in gate if int(r["spec"]["timing"]) == 0}
    out = []
    for r in gate:
        s = start.get(_trajectory(r))
        out.append(value(r) / s if s else float("nan"))
    return out


def quartiles(values: Sequence[float]) -> dict[str, float]:
    """Median and IQR (linear-interpolated quartiles) of the finite values; NaN if none."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"median": float("nan"), "q25": float("nan"), "q75": float("nan"), "n": 0}
    q25, q50, q75 = np.percentile(v, [25, 50, 75])
    return {"median": float(q50), "q25": float(q25), "q75": float(q75), "n": int(v.size)}


def distance_bins(distances: Sequence[float], edges: Sequence[float] = GATE_DISTANCE_EDGES_M) -> list[int]:
    """Bin index of each distance: i with edges[i] <= d < edges[i+1]; the last bin is open-ended.
    A distance below edges[0], negative or non-finite is an error (distances are norms)."""
    e = [float(x) for x in edges]
    if len(e) < 1 or any(b <= a for a, b in zip(e, e[1:])):
        raise ValueError(f"bin edges must be strictly increasing, got {edges}")
    out = []
    for d in distances:
        d = float(d)
        if not math.isfinite(d) or d < e[0]:
            raise ValueError(f"hand-object distance {d} outside [{e[0]}, inf)")
        out.append(int(np.searchsorted(e, d, side="right")) - 1)
    return out


def gate_curve(records: list[dict], label: str, edges: Sequence[float] = GATE_DISTANCE_EDGES_M) -> dict[str, Any]:
    """The gate curve of one head (Fig. 4): gate trials binned by hand–object distance.

    Per bin (pooled over pairs, probe steps, states, rollouts): ‖Δa‖ [m], ‖Δa‖ relative to the
    step-0 value of the same (A, B, k, r), the noise floor [m]; per layer ‖Δh̄_L‖ (absolute and
    relative to step 0), the gradient-write response [m] and alignment cos(Δ motion, u^p); the
    CAA alignment — each as median and IQR. ``by_step``: distance, ‖Δa‖ and noise floor per
    probe step along A.
    """
    gate = _gate_records(records, label)
    layers = list(gate[0]["result"]["layers"])
    rel_a = relative_to_start(gate, lambda r: r["result"]["delta_a_m"])
    rel_h = {L: relative_to_start(gate, lambda r, L=L: r["result"]["layers"][L]["delta_h"]) for L in layers}
    idx = distance_bins([r["result"]["hand_object_m"] for r in gate], edges)
    e = [float(x) for x in edges] + [float("inf")]
    bins = []
    for b in range(len(edges)):
        sel = [i for i, j in enumerate(idx) if j == b]
        if not sel:
            continue
        res = [gate[i]["result"] for i in sel]
        bins.append({
            "lo_m": e[b], "hi_m": e[b + 1], "n": len(sel),
            "steps": sorted({int(gate[i]["spec"]["timing"]) for i in sel}),
            "delta_a_m": quartiles([x["delta_a_m"] for x in res]),
            "delta_a_rel": quartiles([rel_a[i] for i in sel]),
            "noise_floor_m": quartiles([x.get("noise_floor_m") for x in res]),
            "caa_alignment": quartiles([x["caa"].get("alignment") for x in res]),
            "layers": {L: {
                "delta_h": quartiles([x["layers"][L]["delta_h"] for x in res]),
                "delta_h_rel": quartiles([rel_h[L][i] for i in sel]),
                "delta_h_noise": quartiles([x["layers"][L].get("delta_h_noise") for x in res]),
                "write_response_m": quartiles([x["layers"][L].get("write_response_m") for x in res]),
                "write_alignment": quartiles([x["layers"][L].get("write_alignment") for x in res]),
            } for L in layers},
        })
    return {
        "policy": label,
        "dev_untrained": any(r["result"].get("dev_untrained") for r in gate),
        "n_trials": len(gate),
        "pairs": sorted({f"{r['spec']['source']}:{r['spec']['target']}" for r in gate}),
        "probe_steps": sorted({int(r["spec"]["timing"]) for r in gate}),
        "initial_states": sorted({r["spec"]["init_index"] for r in gate}),
        "rollouts": sorted({r["spec"]["rollout"] for r in gate}),
        "distance": "hand-object distance ||p_TCP - p_oA|| (m), world frame link_base; o_A = the source "
                    "task's manipulated object (frame origin: button cap top centre, bowl centre, corn centre)",
        "delta_a": "||mean_h dp(l_B) - mean_h dp(l_A)|| (m), unnormalised chunks, same noise seed for l_A and l_B",
        "noise_floor": "the same for l_A under a second noise seed (0 for a noiseless head)",
        "edges_m": [float(x) for x in edges],
        "layers": layers,
        "site": gate[0]["result"]["site"],
        "bins": bins,
        "by_step": [{"step": t, "hand_object_m": quartiles([r["result"]["hand_object_m"] for r in at]),
                     "delta_a_m": quartiles([r["result"]["delta_a_m"] for r in at]),
                     "noise_floor_m": quartiles([r["result"].get("noise_floor_m") for r in at])}
                    for t in sorted({int(r["spec"]["timing"]) for r in gate})
                    for at in [[r for r in gate if int(r["spec"]["timing"]) == t]]],
        "site_choice": choose_write_site(records, label),
    }


_CSV_QUANTITIES = ("delta_a_m", "delta_a_rel", "noise_floor_m", "caa_alignment")
_CSV_LAYER_QUANTITIES = ("delta_h", "delta_h_rel", "delta_h_noise", "write_response_m", "write_alignment")


def write_gate_curve(curve: dict[str, Any], prefix: str | Path) -> list[Path]:
    """``<prefix>.json`` (the curve), ``<prefix>.csv`` (long format: one row per bin × quantity
    × layer) and ``<prefix>.png`` (plot). Returns the paths written."""
    prefix = Path(prefix)
    prefix.parent.mkdir(parents=True, exist_ok=True)
    paths = [prefix.with_suffix(".json"), prefix.with_suffix(".csv"), prefix.with_suffix(".png")]
    paths[0].write_text(json.dumps(curve, indent=1) + "\n")
    with open(paths[1], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", "lo_m", "hi_m", "n", "quantity", "layer", "median", "q25", "q75"])
        for b in curve["bins"]:
            rows = [(q, "", b[q]) for q in _CSV_QUANTITIES]
            rows += [(q, L, b["layers"][L][q]) for L in curve["layers"] for q in _CSV_LAYER_QUANTITIES]
            for q, L, v in rows:
                w.writerow([curve["policy"], b["lo_m"], b["hi_m"], b["n"], q, L,
                            *(f"{v[k]:.6g}" for k in ("median", "q25", "q75"))])
    gate_curve_plot(curve, paths[2])
    return paths


def gate_curve_plot(curve: dict[str, Any], path: str | Path) -> None:
    """Fig. 4 of one head: (a) ‖Δa‖ and its noise floor, (b) ‖Δh̄_L‖ relative to step 0 per
    layer, (c) write alignment per layer and CAA, each median with IQR vs hand–object distance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bins = curve["bins"]
    x = np.array([b["lo_m"] + 0.5 * ((b["hi_m"] if math.isfinite(b["hi_m"]) else b["lo_m"] + 0.1) - b["lo_m"])
                  for b in bins]) * 1000

    def band(ax, get, label, **kw):
        q = [get(b) for b in bins]
        med = np.array([v["median"] for v in q])
        lo, hi = np.array([v["q25"] for v in q]), np.array([v["q75"] for v in q])
        line, = ax.plot(x, med, marker="o", ms=3, label=label, **kw)
        ax.fill_between(x, lo, hi, alpha=0.15, color=line.get_color())

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    band(axes[0], lambda b: b["delta_a_m"], "‖Δa‖ (ℓ_A→ℓ_B)", color="black")
    if any(b["noise_floor_m"]["median"] > 0 for b in bins):
        band(axes[0], lambda b: b["noise_floor_m"], "noise floor (ℓ_A, 2nd seed)", color="grey", ls="--")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("m (mean translation per step)")
    axes[0].set_title("(a) instruction effect on the action", fontsize=9)
    for L in curve["layers"]:
        mark = " (site)" if L in curve["site"] else ""
        band(axes[1], lambda b, L=L: b["layers"][L]["delta_h_rel"], f"layer {L.split('.')[-1]}{mark}")
        band(axes[2], lambda b, L=L: b["layers"][L]["write_alignment"], f"write @ {L.split('.')[-1]}{mark}")
    band(axes[1], lambda b: b["delta_a_rel"], "‖Δa‖", color="black", ls=":")
    band(axes[2], lambda b: b["caa_alignment"], "CAA @ site", color="black", ls=":")
    axes[1].set_yscale("log")
    axes[1].set_title("(b) ‖Δh̄_L‖ relative to step 0", fontsize=9)
    axes[2].set_ylim(-1.05, 1.05)
    axes[2].set_title("(c) cos(decoded motion change, u^p)", fontsize=9)
    for ax in axes:
        ax.set_xlabel("hand–object distance ‖p_TCP − p_oA‖ (mm)")
        ax.invert_xaxis()
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    untrained = " — UNTRAINED dev policy" if curve.get("dev_untrained") else ""
    fig.suptitle(f"gate curve, head {curve['policy']}: {curve['n_trials']} trials, "
                 f"{len(curve['pairs'])} ordered pairs{untrained}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------- site choice
def choose_write_site(records: list[dict], label: str, gate_factor: float = 0.1, approach_step: int = 30) -> dict:
    """Pick the write site from gate trials (Sec. III-E): the layer whose gradient write best
    aligns the decoded motion with the return direction at *gated* states.

    Gated state: probe step ≥ ``approach_step`` with ‖Δa‖ ≤ ``gate_factor`` × ‖Δa‖ at step 0 of
    the same (A, B, k, r) (the instruction no longer moves the action: the paper's one-to-two
    orders of magnitude). If no state is gated, all states from ``approach_step`` on are used
    (all states if there are none) and ``fallback`` says so. Score per layer = median cosine
    between the write-induced change of the mean translation and u^p; ties → the earlier layer.

    ``causeway eval gate --site-out FILE`` writes the returned dict as YAML; its
    ``adapter_options`` entry, copied into the bundle's ``causeway.yaml``, moves the write there.
    """
    gate = _gate_records(records, label)
    rel = relative_to_start(gate, lambda r: r["result"]["delta_a_m"])
    late = [i for i, r in enumerate(gate) if int(r["spec"]["timing"]) >= approach_step]
    chosen = [i for i in late if rel[i] <= gate_factor]
    fallback = None
    if not chosen:
        chosen = late or list(range(len(gate)))
        fallback = (f"no state with |Δa| <= {gate_factor} x its step-0 value: used all "
                    + (f"{len(chosen)} states from step {approach_step}" if late else f"{len(chosen)} states"))
    gated = [gate[i] for i in chosen]
    layers = list(gated[0]["result"]["layers"])
    table = {}
    for path in layers:
        al = [r["result"]["layers"][path].get("write_alignment") for r in gated]
        resp = [r["result"]["layers"][path].get("write_response_m") for r in gated]
        dh_rel = relative_to_start(gate, lambda r, p=path: r["result"]["layers"][p]["delta_h"])
        table[path] = {
            "median_write_alignment": quartiles(al)["median"],
            "median_write_response_m": quartiles(resp)["median"],
            "median_delta_h_rel": quartiles([dh_rel[i] for i in chosen])["median"],
        }
    scored = [(p, v["median_write_alignment"]) for p, v in table.items() if math.isfinite(v["median_write_alignment"])]
    if not scored:
        raise ValueError("no layer has a finite write alignment")
    best = max(scored, key=lambda pv: (pv[1], -layers.index(pv[0])))[0]
    m = re.match(r"^.*\.(\d+)$", best)  # the adapters (sim VLA, pi05) take the layer index as ``layers``
    return {"policy": label, "write_site": best,
            "adapter_options": {"layers": [int(m.group(1))]} if m else None,
            "criterion": "max median cos(write-induced motion, u^p) at gated states",
            "n_gate_trials": len(gate), "n_gated_states": len(gated),
            "gated": f"probe step >= {approach_step} and |Δa| <= {gate_factor} x its step-0 value",
            "step0_median_delta_a_m": quartiles([r["result"]["delta_a_m"] for r in gate
                                                 if int(r["spec"]["timing"]) == 0])["median"],
            "fallback": fallback, "per_layer": table}
