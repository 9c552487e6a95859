"""The state at handoff: what a switch trial hands to the frozen policy (paper Sec. IV-B "Handoff").

The paper's premise (Sec. III-B, "Validation of the entry basin") is that a policy placed in
S_B(g) recovers its from-scratch rate ρ_B. When Causeway reaches the neighbourhood of T* and B
still fails, the record below says *what* the policy was handed, component by component, so a
failed handoff can be told from a successful one:

* ``position_error_mm``, ``approach_error_deg``, ``roll_rad`` — the errors to T* of the gripper
  phase the hand is in (the closed-phase T* while it holds o_B, else the open-phase one; the
  phase rule of :class:`causeway_core.eval.rollout.ReachMonitor`); roll is the signed Eq. 13 roll
  of the hand relative to R* (:func:`causeway_core.geometry.roll_offset`);
* ``gripper_closure`` — measured closure (0 open … 1 closed);
* ``state_z`` / ``max_abs_state_z`` — ``observation.state`` under the head's own state normaliser
  (z = (s − mean) / std, LeRobot's MEAN_STD statistics in the checkpoint's preprocessor): how far
  outside the demonstrations the proprioception the policy conditions on is;
* ``tcp_speed_mps``, ``tcp_angular_speed_radps``, ``max_joint_speed_radps`` — TCP twist
  J(q)·q̇ (world-aligned) and the fastest arm joint at that instant;
* ``object_displacement_m`` — how far each object moved from its pose at the trial's start;
* ``step`` (steps after the switch) and ``steps_left`` of the target horizon.

``at`` says which moment the record is of: ``"handoff"`` (the write disengaged, or a privileged
reference finished placing / servoing the arm) or ``"end"`` (a trial that never handed off).
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

STATS_FILE_GLOB = "policy_preprocessor_step_*_normalizer_processor.safetensors"


def state_normaliser(bundle: str | Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(mean, std) of ``observation.state`` from a LeRobot checkpoint's normaliser statistics, or
    None when the bundle has none (a user's own adapter)."""
    files = sorted(Path(bundle).glob(STATS_FILE_GLOB))
    if not files:
        return None
    from safetensors.numpy import load_file

    stats = load_file(str(files[0]))
    if "observation.state.mean" not in stats or "observation.state.std" not in stats:
        return None
    return (np.asarray(stats["observation.state.mean"], dtype=float),
            np.asarray(stats["observation.state.std"], dtype=float))


def state_z(state: np.ndarray, normaliser: tuple[np.ndarray, np.ndarray] | None, eps: float = 1e-8) -> np.ndarray | None:
    """z-scores of the policy's proprioception under its normaliser (LeRobot MEAN_STD: (x − μ)/(σ + ε))."""
    if normaliser is None:
        return None
    mean, std = normaliser
    s = np.asarray(state, dtype=float).reshape(-1)
    if s.shape != mean.shape:
        raise ValueError(f"state has {s.shape[0]} entries, the normaliser {mean.shape[0]}")
    return (s - mean) / (std + eps)


def handoff_state(ctx, world, task: str, held_phase: str, initial_objects: dict[str, np.ndarray],
                  step: int, at: str) -> dict[str, Any]:
    """The record of module docstring for the current world state; ``held_phase`` is the gripper
    phase of T* to measure against (OPEN_PHASE / CLOSED_PHASE)."""
    from causeway_core.geometry import Z_AXIS, angle_between, roll_offset
    from causeway_core.observation import policy_state

    wobs = world.observe(render=False)
    objs = {n: p for n, (p, _q) in wobs["objects"].items()}
    p, R = wobs["ee_position"], wobs["ee_rotation"]
    p_star, R_star = ctx.reentry[task].targets[held_phase].world_pose(objs)
    q = world.arm_q()
    qd = world.arm_qvel()
    twist = ctx.kinematics.jacobian(q) @ qd
    z = state_z(policy_state(q, float(wobs["gripper"])), ctx.state_normaliser)
    return {
        "at": at,
        "step": int(step),
        "steps_left": int(ctx.config.protocol.target_horizon - step),
        "target_phase": held_phase,
        "position_error_mm": 1000.0 * float(np.linalg.norm(p_star - p)),
        "approach_error_deg": float(np.degrees(angle_between(R @ Z_AXIS, R_star @ Z_AXIS))),
        "roll_rad": float(roll_offset(R_star, R)),
        "gripper_closure": float(wobs["gripper"]),
        "held": wobs["held"],
        "state_z": None if z is None else [float(v) for v in z],
        "max_abs_state_z": None if z is None else float(np.max(np.abs(z))),
        "tcp_speed_mps": float(np.linalg.norm(twist[:3])),
        "tcp_angular_speed_radps": float(np.linalg.norm(twist[3:])),
        "max_joint_speed_radps": float(np.max(np.abs(qd))),
        "object_displacement_m": {n: float(np.linalg.norm(objs[n] - p0)) for n, p0 in initial_objects.items()},
    }


# ----------------------------------------------------------------------------- report

#: (record key, column title, scale) of the handoff table and plot, in order.
COLUMNS = (
    ("position_error_mm", "position (mm)", 1.0),
    ("approach_error_deg", "approach (deg)", 1.0),
    ("roll_rad", "roll (rad)", 1.0),
    ("gripper_closure", "closure", 1.0),
    ("max_abs_state_z", "max |z| state", 1.0),
    ("tcp_speed_mps", "TCP (mm/s)", 1000.0),
    ("max_joint_speed_radps", "joint (rad/s)", 1.0),
    ("max_object_displacement_mm", "object moved (mm)", 1.0),
    ("steps_left", "steps left", 1.0),
)


def _value(state: dict, key: str) -> float:
    if key == "max_object_displacement_mm":
        moved = state.get("object_displacement_m") or {}
        return 1000.0 * max(moved.values()) if moved else math.nan
    v = state.get(key)
    return math.nan if v is None else float(v)


def handoff_groups(records: list[dict]) -> dict[tuple[str, str, str, str], list[dict]]:
    """{(policy, method, at, outcome): [handoff_state, ...]} of the switch trials that carry a
    handoff record; ``outcome`` is "completed" or "failed" (B's success)."""
    groups: dict[tuple[str, str, str, str], list[dict]] = defaultdict(list)
    for r in records:
        s, res = r["spec"], r["result"]
        state = res.get("handoff_state")
        if s["kind"] != "switch" or "error" in res or not state:
            continue
        groups[(s["policy"], s["method"], state["at"], "completed" if res["success"] else "failed")].append(state)
    return dict(sorted(groups.items()))


def handoff_markdown(groups: dict) -> str:
    """Medians of every component per (policy, method, moment, outcome)."""
    lines = ["### State at handoff: completed vs failed\n\n",
             "Per switch trial, the state the frozen policy was handed (at the write's handoff, or when a "
             "privileged reference finished placing or servoing the arm; `end` = never handed off): errors to "
             "the T* of the hand's gripper phase, measured closure, the largest |z| of the joint state under "
             "the head's own normaliser, TCP and fastest-joint speed, the farthest any object moved since the "
             "trial began, and the steps of the target horizon left. Medians (`causeway_core/eval/handoff.py`).\n\n",
             "| policy | method | at | outcome | n | " + " | ".join(t for _, t, _ in COLUMNS) + " |\n",
             "|---|---|---|---|---|" + "---|" * len(COLUMNS) + "\n"]
    for (policy, method, at, outcome), states in groups.items():
        cells = []
        for key, _, scale in COLUMNS:
            vals = [scale * _value(st, key) for st in states]
            vals = [v for v in vals if v == v]
            cells.append(f"{statistics.median(vals):.2f}" if vals else "—")
        lines.append(f"| {policy} | {method} | {at} | {outcome} | {len(states)} | " + " | ".join(cells) + " |\n")
    return "".join(lines)


def handoff_plot(groups: dict, path: Path, stamp: str = "") -> bool:
    """One panel per component: the handoff-moment values of completed vs failed trials, per
    (policy, method), as strip plots."""
    rows = [(k, v) for k, v in groups.items() if k[2] == "handoff"]
    if not rows:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = sorted({(p, m) for (p, m, _, _), _ in rows})
    fig, axes = plt.subplots(3, 3, figsize=(11, 8))
    for ax, (key, title, scale) in zip(axes.flat, COLUMNS):
        for i, case in enumerate(cases):
            for outcome, dx, color in (("completed", -0.15, "tab:green"), ("failed", 0.15, "tab:red")):
                vals = [scale * _value(st, key) for st in groups.get((*case, "handoff", outcome), [])]
                vals = [v for v in vals if v == v]
                if vals:
                    jitter = np.linspace(-0.08, 0.08, len(vals)) if len(vals) > 1 else [0.0]
                    ax.scatter(np.full(len(vals), i + dx) + jitter, vals, s=6, color=color, alpha=0.6,
                               label=outcome if (i == 0 and key == COLUMNS[0][0]) else None)
        ax.set_xticks(range(len(cases)), [f"{p}\n{m}" for p, m in cases], fontsize=7)
        ax.set_title(title, fontsize=9)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"State at handoff, completed vs failed{stamp}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


__all__ = ["COLUMNS", "handoff_groups", "handoff_markdown", "handoff_plot", "handoff_state", "state_normaliser",
           "state_z"]
