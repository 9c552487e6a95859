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
* ``gate`` (Sec. III-E, Fig. 4): at probe step t along A, ‖Δa‖ = ‖mean_h Δp(ℓ_B) − mean_h Δp(ℓ_A)‖
  (mean translational difference of the two chunks, same noise); per candidate layer L (the
  siblings of the write site's layer) ‖Δh̄_L‖ (mean action-token hidden state, ℓ_B vs ℓ_A); and
  the gradient-write response at L: the change of the decoded mean translation when δ = α_p ĝ^p
  (position channel toward B's open-phase T*) is written at L, its norm and its cosine with u^p;
  plus the same for the CAA direction (instruction difference) at the configured site.
"""

from __future__ import annotations

import copy
import re
import statistics
from typing import Any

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
def _run_source(spec: TrialSpec, ctx, steps: int):
    from causeway_core.eval.methods import build_controller
    from causeway_core.eval.rollout import Driver, seed_everything

    seed_everything(spec.seed)
    ctx.world.reset(spec.source, spec.init_index, spec.rollout, render=False)
    controller, _ = build_controller(ctx, "bare")
    controller.instruct(ctx.library[spec.source].instruction)
    driver = Driver(ctx, controller, ctx.config.protocol.n_action_steps)
    for _ in range(steps):
        driver.step()
    return controller, driver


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
    controller, driver = _run_source(spec, ctx, t)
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
    p_star, R_star = ctx.reentry[spec.target].targets[OPEN_PHASE].world_pose(object_positions(world))
    p, R = perturbed_target(p_star, R_star, comp, off)
    ik = ctx.kinematics.ik(p, R, world.arm_q())
    closure = 1.0 if (comp == "gripper" and off >= 0.5) else 0.0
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
    driver = Driver(ctx, controller, ctx.config.protocol.n_action_steps)
    success, steps = world.success(spec.target), 0
    while steps < ctx.config.diagnostics.tolerance.horizon and not success:
        driver.step()
        steps += 1
        success = world.success(spec.target)
    return {"success": bool(success), "steps": steps, "ik_converged": bool(ik.converged),
            "in_basin": bool(basin.inside), "basin_failing": list(basin.failing),
            "dev_untrained": bool(ctx.dev_untrained)}


def run_gate(spec: TrialSpec, ctx) -> dict[str, Any]:
    from causeway_core.baselines import CAAConfig, SiteMeanCapture, caa_decode
    from causeway_core.eval.methods import object_positions
    from causeway_core.eval.rollout import robot_observation
    from causeway_core.geometry import channel_directions
    from causeway_core.observation import policy_inputs
    from causeway_core.state import OPEN_PHASE
    from causeway_core.write.engine import WriteEngine
    from causeway_core.write.site import WriteSite

    t = int(spec.timing)
    _run_source(spec, ctx, t)
    world, policy = ctx.world, ctx.policy
    wobs = world.observe(render=True)
    ro = robot_observation(wobs)
    inputs = policy_inputs(ro)
    lib = ctx.library
    ell_a, ell_b = lib[spec.source].instruction, lib[spec.target].instruction
    hand_object = float(np.linalg.norm(wobs["ee_position"] - ro.object_positions[lib[spec.source].manipulated_object]))

    layers = candidate_layers(policy)
    site = policy.write_site
    per_layer: dict[str, dict[str, float]] = {}
    # instruction effect on the action and on every candidate layer (same noise for ℓ_A and ℓ_B)
    probe = copy.copy(policy)
    probe.write_site = WriteSite(layer_paths=tuple(layers), token_axis=site.token_axis,
                                 num_action_tokens=site.num_action_tokens)
    hidden = {}
    with torch.no_grad():
        ctx_b = policy.prepare(inputs, ell_b)
        ctx_a = policy.prepare(inputs, ell_a)
        if ctx_b.noise is not None:
            ctx_a.noise = ctx_b.noise
        if "seed" in ctx_b.extras:
            ctx_a.extras["seed"] = ctx_b.extras["seed"]
        for name, c in (("b", ctx_b), ("a", ctx_a)):
            caps = []
            for path in layers:
                single = copy.copy(policy)
                single.write_site = WriteSite(layer_paths=(path,), token_axis=site.token_axis,
                                              num_action_tokens=site.num_action_tokens)
                caps.append(SiteMeanCapture(single))
            for cap in caps:
                cap.__enter__()
            try:
                chunk = policy.unnormalize(policy.decode_from(c).float())
            finally:
                for cap in caps:
                    cap.__exit__(None, None, None)
            hidden[name] = ([cap.mean() for cap in caps], _mean_translation(chunk))
    delta_a = float(np.linalg.norm(hidden["b"][1] - hidden["a"][1]))
    for i, path in enumerate(layers):
        per_layer[path] = {"delta_h": float((hidden["b"][0][i] - hidden["a"][0][i]).norm())}

    # gradient-write response at each candidate layer, position channel toward B's open-phase T*
    p, R = wobs["ee_position"], wobs["ee_rotation"]
    p_star, R_star = ctx.reentry[spec.target].targets[OPEN_PHASE].world_pose(object_positions(world))
    u_p = channel_directions(p_star, R_star, p, R).u_p
    gain = float(ctx.gains.position)
    for path in layers:
        single = copy.copy(policy)
        single.write_site = WriteSite(layer_paths=(path,), token_axis=site.token_axis,
                                      num_action_tokens=site.num_action_tokens)
        try:
            res = WriteEngine(single).step(inputs, ell_b, {"position": u_p}, {"position": gain})
            change = _mean_translation(res.chunk) - _mean_translation(res.bare_chunk)
            n = float(np.linalg.norm(change))
            per_layer[path]["write_response_m"] = n
            per_layer[path]["write_alignment"] = float(change @ u_p / n) if n > 0 else 0.0
        except (FloatingPointError, RuntimeError, ValueError) as exc:
            per_layer[path]["write_error"] = str(exc)
    caa = {}
    try:
        bare = _mean_translation(policy.decode(inputs, ell_b))
        change = _mean_translation(caa_decode(policy, inputs, ell_a, ell_b, CAAConfig(gain=gain))) - bare
        n = float(np.linalg.norm(change))
        caa = {"response_m": n, "alignment": float(change @ u_p / n) if n > 0 else 0.0}
    except (FloatingPointError, RuntimeError, ValueError) as exc:
        caa = {"error": str(exc)}
    return {"delta_a_m": delta_a, "hand_object_m": hand_object, "layers": per_layer, "site": list(site.layer_paths),
            "caa": caa, "dev_untrained": bool(ctx.dev_untrained)}


def run_diagnostic_trial(spec: TrialSpec, ctx) -> dict[str, Any]:
    if spec.kind == "escape":
        return run_escape(spec, ctx)
    if spec.kind == "tolerance":
        return run_tolerance(spec, ctx)
    if spec.kind == "gate":
        return run_gate(spec, ctx)
    raise ValueError(f"no diagnostic for trial kind {spec.kind!r}")


# ----------------------------------------------------------------------------- site choice
def choose_write_site(records: list[dict], label: str, gate_factor: float = 0.1, approach_step: int = 30) -> dict:
    """Pick the write site from gate trials (Sec. III-E): the layer whose gradient write best
    aligns the decoded motion with the return direction at *gated* states.

    Gated state: probe step ≥ ``approach_step`` with ‖Δa‖ ≤ ``gate_factor`` × the median ‖Δa‖ at
    step 0 (the instruction no longer moves the action). If no state is gated, all states from
    ``approach_step`` on are used and ``fallback`` says so. Score per layer = median cosine
    between the write-induced change of the mean translation and u^p; ties → the earlier layer.
    """
    gate = [r for r in records if r["spec"]["kind"] == "gate" and r["spec"]["policy"] == label and "error" not in r["result"]]
    if not gate:
        raise ValueError(f"no gate trials for policy {label!r}")
    start = [r["result"]["delta_a_m"] for r in gate if int(r["spec"]["timing"]) == 0]
    ref = statistics.median(start) if start else None
    late = [r for r in gate if int(r["spec"]["timing"]) >= approach_step]
    gated = [r for r in late if ref is not None and r["result"]["delta_a_m"] <= gate_factor * ref]
    fallback = None
    if not gated:
        gated = late or gate
        fallback = f"no state with |Δa| <= {gate_factor} x step-0 median: used all states from step {approach_step}"
    layers = list(gated[0]["result"]["layers"])
    table = {}
    for path in layers:
        al = [r["result"]["layers"][path].get("write_alignment") for r in gated]
        al = [a for a in al if a is not None]
        resp = [r["result"]["layers"][path].get("write_response_m") for r in gated]
        resp = [a for a in resp if a is not None]
        dh0 = [r["result"]["layers"][path]["delta_h"] for r in gate if int(r["spec"]["timing"]) == 0]
        dhl = [r["result"]["layers"][path]["delta_h"] for r in gated]
        table[path] = {
            "median_write_alignment": statistics.median(al) if al else float("nan"),
            "median_write_response_m": statistics.median(resp) if resp else float("nan"),
            "delta_h_attenuation": (statistics.median(dhl) / statistics.median(dh0)) if dh0 and dhl and statistics.median(dh0) > 0 else float("nan"),
        }
    scored = [(p, v["median_write_alignment"]) for p, v in table.items() if v["median_write_alignment"] == v["median_write_alignment"]]
    if not scored:
        raise ValueError("no layer has a finite write alignment")
    best = max(scored, key=lambda pv: (pv[1], -layers.index(pv[0])))[0]
    return {"policy": label, "write_site": best, "criterion": "max median cos(write-induced motion, u^p) at gated states",
            "n_gate_trials": len(gate), "n_gated_states": len(gated), "step0_median_delta_a_m": ref,
            "fallback": fallback, "per_layer": table}
