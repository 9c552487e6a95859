"""``causeway report RESULTS``: Table I-shaped Markdown + CSV with Wilson intervals, and PNG plots.

Every cell prints its 95 % Wilson interval and n; a cell without trials prints "–" (never 0).

From-scratch success (ρ_B, Sec. III-A): rows = policies, columns = tasks (``scratch`` trials).

Islands (ρ_{A→B} of Eq. 1 with the bare switch, Sec. V-A): per policy, rows = every
ordered pair A→B of the task library, columns = bare-switch success at Step 30 / Step 60 / After,
the fraction of "After" trials in which A had completed (else the switch came at the source
horizon), and ρ_B from scratch next to it. A task island shows as a low switch rate beside a
high ρ_B.

Table I: per policy, rows = methods, columns = success (%) at Step 30 / Step 60 /
After (A done) / Avg (mean of the three timing rates, as the paper averages), Reach (% trials
reaching the handoff neighbourhood of T*) and Fin∣R (% successes among reaching trials); every
cell prints its 95 % Wilson interval and n. Cross-object pairs form the main table; same-object
pairs (o_A = o_B: plate ↔ shelf, H4) a separate one. Plots: per-target success (causeway vs bare,
pooled over sources, timings, states, rollouts), escape map with |F(s)|, tolerance curves, gate
curves. A report of a development bundle (untrained policy) is stamped as such.

Handoff states (:mod:`causeway_core.eval.handoff`): per policy × method, the state the policy
was handed, completed vs failed trials (table of medians and a strip plot per component).

Provenance: which bundle, code version and T* rule each label's trials ran; a file in which one
label's trials come from different bundles or T* rules is refused unless ``--allow-mixed`` (then
the report says so), and different code versions under one label are pooled with a warning — no
table pools them silently.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
from collections import Counter, defaultdict
from pathlib import Path

from causeway_core.eval.config import METHODS, TIMINGS
from causeway_core.eval.handoff import handoff_groups, handoff_markdown, handoff_plot
from causeway_core.eval.trials import ResultsFile

Z95 = 1.959963984540054
TIMING_LABEL = {"30": "Step 30", "60": "Step 60", "done": "After"}
MISSING = "–"


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float, float]:
    """(p, low, high) of the Wilson score interval for k successes in n trials."""
    if n <= 0:
        return float("nan"), float("nan"), float("nan")
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return p, max(0.0, centre - half), min(1.0, centre + half)


def _cell(k: int, n: int) -> str:
    if n == 0:
        return MISSING
    p, lo, hi = wilson(k, n)
    return f"{100 * p:.1f} [{100 * lo:.0f}, {100 * hi:.0f}] (n={n})"


def _ok(records: list[dict], kind: str):
    """(spec, result) of the finished, non-errored trials of one kind."""
    for r in records:
        if r["spec"]["kind"] == kind and "error" not in r["result"]:
            yield r["spec"], r["result"]


def scratch_counts(records: list[dict]) -> dict[tuple[str, str], list[int]]:
    """{(policy, task): [successes, trials]} of the from-scratch trials."""
    acc: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
    for s, res in _ok(records, "scratch"):
        a = acc[(s["policy"], s["target"])]
        a[0] += int(res["success"])
        a[1] += 1
    return acc


def scratch_markdown(acc: dict, tasks: list[str]) -> str:
    policies = sorted({p for p, _ in acc})
    lines = ["### From-scratch success ρ_B\n\n",
             "ℓ_B (bare) from each clean initial state; success (%) with 95 % Wilson interval and n.\n\n",
             "| Policy | " + " | ".join(tasks) + " |\n|---|" + "---|" * len(tasks) + "\n"]
    for p in policies:
        lines.append(f"| {p} | " + " | ".join(_cell(*acc.get((p, t), (0, 0))) for t in tasks) + " |\n")
    return "".join(lines)


def grasp_rows(records: list[dict], library) -> list[dict]:
    """Per (policy, task, outcome) of the from-scratch pick-and-place trials that report their
    grasp (rollout.GraspMonitor): trials, grasped, and the medians over the grasped of the TCP
    height above the object's centre at the grasp (mm), steps held, lift (mm) and closure command
    while held."""
    groups: dict[tuple[str, str, bool], list[dict]] = defaultdict(list)
    for s, res in _ok(records, "scratch"):
        if "grasp_step" in res and library[s["target"]].has_grasp:
            groups[(s["policy"], s["target"], bool(res["success"]))].append(res)
    rows = []
    for (policy, task, success), rs in sorted(groups.items()):
        held = [r for r in rs if r["grasp_step"] is not None]
        med = lambda key, scale=1.0: statistics.median(scale * r[key] for r in held) if held else math.nan  # noqa: E731
        rows.append({"policy": policy, "task": task, "outcome": "success" if success else "failure", "n": len(rs),
                     "grasped": len(held), "grasp_tcp_height_mm": med("grasp_tcp_height_m", 1000.0),
                     "held_steps": med("held_steps"), "lift_mm": med("lift_m", 1000.0),
                     "closure_command_held": med("closure_command_held")})
    return rows


def grasp_markdown(rows: list[dict]) -> str:
    lines = ["### Grasps of the from-scratch pick-and-place trials\n\n",
             "Medians over the trials that grasped (both finger pads on the object): TCP height above the "
             "object's centre at the first grasp, steps held, lift of the object, closure command while held.\n\n",
             "| policy | task | outcome | n | grasped | TCP height (mm) | held steps | lift (mm) | closure cmd |\n",
             "|---|---|---|---|---|---|---|---|---|\n"]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['task']} | {r['outcome']} | {r['n']} | {r['grasped']} | "
                     f"{r['grasp_tcp_height_mm']:.1f} | {r['held_steps']:.0f} | {r['lift_mm']:.0f} | "
                     f"{r['closure_command_held']:.2f} |\n")
    return "".join(lines)


def islands_rows(records: list[dict], library, scratch: dict) -> list[dict]:
    """Per policy with bare-switch or scratch trials, one row per ordered pair (A, B) of the
    library: bare-switch (k, n) per timing, A-completed (k, n) of the "done" trials, ρ_B (k, n)."""
    from causeway_core.eval.trials import task_pairs

    sw: dict[tuple, list[int]] = defaultdict(lambda: [0, 0])
    a_done: dict[tuple, list[int]] = defaultdict(lambda: [0, 0])
    for s, res in _ok(records, "switch"):
        if s["method"] != "bare":
            continue
        key = (s["policy"], s["source"], s["target"])
        sw[key + (s["timing"],)][0] += int(res["success"])
        sw[key + (s["timing"],)][1] += 1
        if s["timing"] == "done":
            a_done[key][0] += int(res["source_completed"])
            a_done[key][1] += 1
    policies = sorted({k[0] for k in sw} | {p for p, _ in scratch})
    rows = []
    for p in policies:
        for a, b in task_pairs(library):
            row = {"policy": p, "source": a, "target": b, "a_completed": tuple(a_done.get((p, a, b), (0, 0))),
                   "scratch": tuple(scratch.get((p, b), (0, 0)))}
            row.update({t: tuple(sw.get((p, a, b, t), (0, 0))) for t in TIMINGS})
            rows.append(row)
    return rows


def islands_markdown(rows: list[dict], policy: str) -> str:
    lines = [f"### Islands: bare switch vs from scratch ({policy})\n\n",
             "Bare-switch success (%) of B after ℓ_A ran to the switch, 95 % Wilson interval and n; "
             "\"A done\" = share of the After trials in which A had completed (else the switch came at "
             "the source horizon); ρ_B = B from scratch.\n\n",
             "| A → B | Step 30 | Step 60 | After | A done | ρ_B from scratch |\n|---|---|---|---|---|---|\n"]
    for r in rows:
        if r["policy"] == policy:
            lines.append(f"| {r['source']} → {r['target']} | " + " | ".join(_cell(*r[t]) for t in TIMINGS)
                         + f" | {_cell(*r['a_completed'])} | {_cell(*r['scratch'])} |\n")
    return "".join(lines)


def write_scratch_csv(acc: dict, path: Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", "task", "k", "n", "rate", "wilson_low", "wilson_high"])
        for (p, t), (k, n) in sorted(acc.items()):
            w.writerow([p, t, k, n, *wilson(k, n)])


def write_islands_csv(rows: list[dict], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["policy", "source", "target", "metric", "k", "n", "rate", "wilson_low", "wilson_high"])
        for r in rows:
            for metric in (*TIMINGS, "a_completed", "scratch"):
                k, n = r[metric]
                if n:
                    w.writerow([r["policy"], r["source"], r["target"], metric, k, n, *wilson(k, n)])


def switch_table(records: list[dict], library, same_object: bool) -> list[dict]:
    """Rows {policy, method, per timing (k, n), reach (k, n), fin (k, n)}."""
    from causeway_core.eval.trials import same_object as is_same

    acc: dict[tuple[str, str], dict] = defaultdict(lambda: {"t": defaultdict(lambda: [0, 0]), "reach": [0, 0], "fin": [0, 0]})
    for r in records:
        s, res = r["spec"], r["result"]
        if s["kind"] != "switch" or "error" in res:
            continue
        if is_same(library, s["source"], s["target"]) != same_object:
            continue
        a = acc[(s["policy"], s["method"])]
        a["t"][s["timing"]][0] += int(res["success"])
        a["t"][s["timing"]][1] += 1
        a["reach"][0] += int(res["reached"])
        a["reach"][1] += 1
        if res["reached"]:
            a["fin"][0] += int(res["success"])
            a["fin"][1] += 1
    rows = []
    for (policy, method), a in sorted(acc.items(), key=lambda kv: (kv[0][0], METHODS.index(kv[0][1]))):
        row = {"policy": policy, "method": method}
        rates = []
        for t in TIMINGS:
            k, n = a["t"][t]
            row[t] = (k, n)
            if n:
                rates.append(k / n)
        row["avg"] = sum(rates) / len(rates) if rates else float("nan")
        row["avg_partial"] = 0 < len(rates) < len(TIMINGS)
        row["avg_n"] = sum(a["t"][t][1] for t in TIMINGS)
        row["reach"] = tuple(a["reach"])
        row["fin"] = tuple(a["fin"])
        rows.append(row)
    return rows


def per_target_rows(records: list[dict], library, scratch: dict) -> list[dict]:
    """Cross-object switch success per (policy, target, method), each timing (k, n) pooled over
    sources, states and rollouts, beside ρ_B (k, n) from the file's from-scratch trials."""
    from causeway_core.eval.trials import same_object as is_same

    acc: dict[tuple[str, str, str], dict] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for s, res in _ok(records, "switch"):
        if is_same(library, s["source"], s["target"]):
            continue
        a = acc[(s["policy"], s["target"], s["method"])]
        for key in (s["timing"], "all"):
            a[key][0] += int(res["success"])
            a[key][1] += 1
    order = list(library)
    rows = []
    for (policy, target, method), a in sorted(acc.items(), key=lambda kv: (kv[0][0], order.index(kv[0][1]),
                                                                           METHODS.index(kv[0][2]))):
        rows.append({"policy": policy, "target": target, "method": method, "scratch": tuple(scratch.get((policy, target), (0, 0))),
                     **{t: tuple(a[t]) for t in (*TIMINGS, "all")}})
    return rows


def per_target_markdown(rows: list[dict]) -> str:
    """The per-target table, with each rate over ρ_B (the paper's premise: Placement at T*
    recovers ρ_B, target ≥ 0.9 ρ_B at steps 30 and 60)."""
    lines = ["### Per target (cross-object pairs)\n\n",
             "Success (%) per target task B, pooled over sources; ρ_B from this file's from-scratch trials; "
             "÷ρ_B = the rate at steps 30 / 60 over ρ_B.\n\n",
             "| policy | target | method | Step 30 | Step 60 | After | all | ρ_B | ÷ρ_B (30 / 60) |\n",
             "|---|---|---|---|---|---|---|---|---|\n"]
    for r in rows:
        ks, ns = r["scratch"]
        ratio = MISSING
        if ns and ks:
            parts = [f"{(r[t][0] / r[t][1]) / (ks / ns):.2f}" if r[t][1] else MISSING for t in ("30", "60")]
            ratio = " / ".join(parts)
        lines.append(f"| {r['policy']} | {r['target']} | {r['method']} | "
                     + " | ".join(f"{r[t][0]}/{r[t][1]}" if r[t][1] else MISSING for t in (*TIMINGS, "all"))
                     + f" | {_cell(ks, ns)} | {ratio} |\n")
    return "".join(lines)


def table_markdown(rows: list[dict], title: str) -> str:
    head = "| Policy | Method | Step 30 | Step 60 | After | Avg. | Reach | Fin∣R |\n|---|---|---|---|---|---|---|---|\n"
    lines = [f"### {title}\n", "Success (%) with 95 % Wilson interval and trial count per cell; Avg. = mean of "
             "the timing rates (* over the timings present only). References (placement, servos) use "
             "privileged state manipulation.\n\n", head]
    for r in rows:
        avg = MISSING if r["avg"] != r["avg"] else f"{100 * r['avg']:.1f}" + ("*" if r["avg_partial"] else "")
        lines.append(f"| {r['policy']} | {r['method']} | " + " | ".join(_cell(*r[t]) for t in TIMINGS)
                     + f" | {avg} | {_cell(*r['reach'])} | {_cell(*r['fin'])} |\n")
    return "".join(lines)


def write_csv(rows: list[dict], path: Path, block: str) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(["block", "policy", "method", "metric", "k", "n", "rate", "wilson_low", "wilson_high"])
        for r in rows:
            for metric in (*TIMINGS, "reach", "fin"):
                k, n = r[metric]
                p, lo, hi = wilson(k, n)
                w.writerow([block, r["policy"], r["method"], metric, k, n, p, lo, hi])
            w.writerow([block, r["policy"], r["method"], "avg", "", r["avg_n"], r["avg"], "", ""])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def per_target_plot(records: list[dict], path: Path, stamp: str) -> bool:
    acc = defaultdict(lambda: [0, 0])
    for r in records:
        s, res = r["spec"], r["result"]
        if s["kind"] == "switch" and "error" not in res and s["method"] in ("bare", "causeway"):
            a = acc[(s["policy"], s["target"], s["method"])]
            a[0] += int(res["success"])
            a[1] += 1
    if not acc:
        return False
    scratch = scratch_counts(records)
    plt = _plt()
    keys = sorted({(p, t) for p, t, _ in acc})
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(keys)), 3.2))
    for i, (p, t) in enumerate(keys):
        for j, (m, color) in enumerate((("bare", "white"), ("causeway", "tab:blue"))):
            k, n = acc.get((p, t, m), [0, 0])
            if n:
                rate, lo, hi = wilson(k, n)
                ax.bar(i + (j - 0.5) * 0.38, 100 * rate, 0.36, color=color, edgecolor="black",
                       yerr=[[100 * max(0.0, rate - lo)], [100 * max(0.0, hi - rate)]], capsize=2, label=m if i == 0 else None)
        k, n = scratch.get((p, t), (0, 0))
        if n:
            ax.hlines(100 * k / n, i - 0.4, i + 0.4, colors="tab:red", linestyles="dashed",
                      label="ρ_B from scratch" if i == 0 else None)
    ax.set_xticks(range(len(keys)), [f"{p}\n{t}" for p, t in keys], fontsize=8)
    ax.set_ylabel("switch success (%)")
    ax.set_ylim(0, 100)
    ax.set_title(f"Per-target success (pooled){stamp}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def escape_map_plot(records: list[dict], library, threshold: float, path: Path, stamp: str) -> list[dict]:
    acc = defaultdict(lambda: [0, 0])
    fgeo = defaultdict(list)
    for r in records:
        s, res = r["spec"], r["result"]
        if s["kind"] != "escape" or "error" in res:
            continue
        key = (s["policy"], s["source"], int(s["timing"]))
        a = acc[key + (s["target"],)]
        a[0] += int(res["reached"])
        a[1] += 1
        fgeo[key].append(len(res["executable_set"]))
    if not acc:
        return []
    states = sorted({k[:3] for k in acc})
    tasks = list(library)
    rows, grid = [], []
    for st in states:
        rates = [acc[st + (t,)][0] / acc[st + (t,)][1] if acc[st + (t,)][1] else float("nan") for t in tasks]
        n_f = sum(1 for x in rates if x == x and x >= threshold)
        geo = sum(fgeo[st]) / len(fgeo[st])
        rows.append({"policy": st[0], "source": st[1], "step": st[2], "rates": dict(zip(tasks, rates)),
                     "F_behavioural": n_f, "F_geometric_mean": geo})
        grid.append(rates + [n_f / len(tasks)])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(1.0 * len(tasks) + 3, 0.35 * len(states) + 1.5))
    im = ax.imshow(grid, vmin=0, vmax=1, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(tasks) + 1), tasks + ["|F(s)|/N"], rotation=30, fontsize=8)
    ax.set_yticks(range(len(states)), [f"{p}:{a}@{t}" for p, a, t in states], fontsize=7)
    for i, row in enumerate(rows):
        ax.text(len(tasks), i, f"{row['F_behavioural']} ({row['F_geometric_mean']:.1f})", ha="center", va="center",
                fontsize=7, color="red" if row["F_behavioural"] <= 1 else "white")
    fig.colorbar(im, ax=ax, label="reach rate")
    ax.set_title(f"Escape map: behavioural |F(s)| (geometric Eq. 3 mean){stamp}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return rows


def tolerance_plot(records: list[dict], path: Path, stamp: str) -> list[dict]:
    acc = defaultdict(lambda: [0, 0])
    for r in records:
        s, res = r["spec"], r["result"]
        if s["kind"] != "tolerance" or "error" in res:
            continue
        a = acc[(s["policy"], s["probe"]["component"], s["target"], float(s["probe"]["offset"]))]
        a[0] += int(res["success"])
        a[1] += 1
    if not acc:
        return []
    comps = [c for c in ("position", "approach", "roll", "gripper") if any(k[1] == c for k in acc)]
    plt = _plt()
    fig, axes = plt.subplots(1, len(comps), figsize=(3.2 * len(comps), 2.8), squeeze=False)
    unit = {"position": "m", "approach": "deg", "roll": "rad", "gripper": "closure"}
    rows = []
    for ax, c in zip(axes[0], comps):
        for (p, t) in sorted({(k[0], k[2]) for k in acc if k[1] == c}):
            xs = sorted(k[3] for k in acc if k[:3] == (p, c, t))
            ys = [acc[(p, c, t, x)][0] / acc[(p, c, t, x)][1] for x in xs]
            ax.plot(xs, [100 * y for y in ys], marker="o", lw=1, label=f"{p}:{t}")
            rows += [{"policy": p, "component": c, "task": t, "offset": x, "k": acc[(p, c, t, x)][0],
                      "n": acc[(p, c, t, x)][1]} for x in xs]
        ax.set_xlabel(f"{c} offset ({unit[c]})")
        ax.set_ylim(-5, 105)
        ax.set_ylabel("success (%)")
    axes[0][0].legend(fontsize=6)
    fig.suptitle(f"Entry-basin tolerance around T*{stamp}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return rows


def gate_plot(records: list[dict], path: Path, stamp: str) -> bool:
    gate = [r for r in records if r["spec"]["kind"] == "gate" and "error" not in r["result"]]
    if not gate:
        return False
    plt = _plt()
    layers = list(gate[0]["result"]["layers"])
    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    d = [r["result"]["hand_object_m"] * 1000 for r in gate]
    axes[0].scatter(d, [max(r["result"]["delta_a_m"], 1e-9) for r in gate], s=8, color="black", label="‖Δa‖ (m)")
    for L in layers:
        axes[0].scatter(d, [max(r["result"]["layers"][L]["delta_h"], 1e-9) for r in gate], s=6, label=f"‖Δh‖ {L.split('.')[-1]}")
        axes[1].scatter(d, [r["result"]["layers"][L].get("write_alignment", float("nan")) for r in gate], s=6,
                        label=f"write @ {L.split('.')[-1]}")
    axes[1].scatter(d, [r["result"]["caa"].get("alignment", float("nan")) for r in gate], s=6, marker="x",
                    color="red", label="CAA direction")
    axes[0].set_yscale("log")
    for ax in axes:
        ax.set_xlabel("hand–object distance (mm)")
        ax.invert_xaxis()
        ax.legend(fontsize=6)
    axes[0].set_title("instruction effect (gate)", fontsize=9)
    axes[1].set_title("cos(decoded motion change, u^p)", fontsize=9)
    fig.suptitle(f"Gate curve per layer{stamp}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


PROVENANCE_KEYS = ("bundle_digest", "code_digest", "target_rule")


def provenance_rows(records: list[dict]) -> list[dict]:
    """Trials per (policy label, bundle digest, code digest, T* rule); "unrecorded" for records
    made before trials carried their provenance."""
    counts: dict[tuple, int] = defaultdict(int)
    for r in records:
        res = r["result"]
        key = (r["spec"]["policy"], *("/".join(res[k]) if isinstance(res.get(k), list) else str(res.get(k, "unrecorded"))
                                      for k in PROVENANCE_KEYS))
        counts[key] += 1
    return [{"policy": k[0], **dict(zip(PROVENANCE_KEYS, k[1:])), "trials": n} for k, n in sorted(counts.items())]


def mixed_labels(rows: list[dict], keys: tuple[str, ...] = ("bundle_digest", "target_rule")) -> list[str]:
    """Policy labels whose trials differ in any of ``keys`` (default: the bundle or the T* rule)."""
    seen: dict[str, set] = defaultdict(set)
    for r in rows:
        seen[r["policy"]].add(tuple(r[k] for k in keys))
    return sorted(p for p, versions in seen.items() if len(versions) > 1)


def provenance_markdown(rows: list[dict], mixed: list[str], mixed_code: list[str]) -> str:
    lines = ["### Provenance\n\n",
             "Which bundle (digest of its weights, configs, T* and M_B), code (digest of causeway_core, "
             "sim_bridge and hardware_config/config) and T* rule each label's trials ran.\n\n",
             "| policy | bundle | code | T* rule | trials |\n|---|---|---|---|---|\n"]
    lines += [f"| {r['policy']} | {r['bundle_digest']} | {r['code_digest']} | {r['target_rule']} | {r['trials']} |\n"
              for r in rows]
    if mixed:
        lines.append(f"\n**Mixed bundles** under {', '.join(mixed)} (report made with --allow-mixed): their tables "
                     "pool trials of different bundles or T* rules.\n")
    if mixed_code:
        lines.append(f"\n**Mixed code versions** under {', '.join(mixed_code)}: their trials ran different code "
                     "(rows above); the tables pool them.\n")
    return "".join(lines)


def envelope_rows(records: list[dict]) -> list[dict]:
    """Per (trial kind, method): what safety.yaml's envelope did in the trials (the harness runs the
    node's envelope: eval.rollout) — trials with a hold, holds by cause, rate-limited commands.
    Records without the fields (a harness before the envelope ran in it) are counted apart."""
    groups: dict[tuple[str, str], dict] = {}
    for r in records:
        res = r["result"]
        if "error" in res or r["spec"]["kind"] not in ("scratch", "switch"):
            continue
        g = groups.setdefault((r["spec"]["kind"], r["spec"]["method"]),
                              {"trials": 0, "without": 0, "held": 0, "causes": Counter(), "rate_limited": 0})
        g["trials"] += 1
        if "envelope_holds" not in res:
            g["without"] += 1
            continue
        g["held"] += int(bool(res["envelope_holds"]))
        g["causes"].update(res["envelope_holds"])
        g["rate_limited"] += int(res.get("rate_limited", 0))
    return [{"kind": k, "method": m, **g} for (k, m), g in sorted(groups.items())]


def envelope_markdown(rows: list[dict]) -> str:
    out = ["### Safety envelope (safety.yaml, as on the robot)\n\n",
           "| trials | method | n | trials with a hold | holds by cause | rate-limited commands | without envelope |\n",
           "|---|---|---|---|---|---|---|\n"]
    for r in rows:
        causes = ", ".join(f"{c} {n}" for c, n in sorted(r["causes"].items())) or "–"
        out.append(f"| {r['kind']} | {r['method']} | {r['trials']} | {r['held']} | {causes} | {r['rate_limited']} | "
                   f"{r['without'] or ''} |\n")
    return "".join(out)


def build_report(results: str | Path, out_dir: str | Path, command: str = "", allow_mixed: bool = False) -> Path:
    from causeway_core.eval.config import load_eval_config
    from causeway_core.tasks import load_task_library as tasks

    library = tasks()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records = ResultsFile(results).latest()
    if not records:
        raise SystemExit(f"{results}: no trial records")
    provenance = provenance_rows(records)
    mixed = mixed_labels(provenance)
    if mixed and not allow_mixed:
        raise SystemExit(f"{results}: the trials of {', '.join(mixed)} come from more than one bundle or T* rule "
                         "(see each record's bundle_digest / target_rule); split the file, or pass --allow-mixed to "
                         "pool them with a warning in the report")
    dev = any(r["result"].get("dev_untrained") for r in records)
    errors = sum(1 for r in records if "error" in r["result"])
    stamp = " — UNTRAINED dev policy: NOT RESULTS" if dev else ""
    name = Path(results).stem
    md = [f"# Evaluation report: {name}\n\n"]
    if dev:
        md.append("> **Development run with an UNTRAINED policy (DEV_UNTRAINED bundle). These numbers are "
                  "meaningless and are not results.**\n\n")
    md.append(f"Source: `{results}` ({len(records)} trial records, {errors} errored trials excluded).\n")
    if command:
        md.append(f"Report command: `{command}`\n")
    meta = Path(str(results) + ".meta.jsonl")
    if meta.is_file():
        md.append("\nSweep commands (from the meta file):\n\n")
        for line in meta.read_text().splitlines():
            import json

            m = json.loads(line)
            where = m["backend"] if m["backend"] == "serial" else f"{m['backend']} x{m['workers']}"
            md.append(f"- `{m['command']}` (git {str(m.get('git_commit'))[:10]}, {where}, {m.get('device', 'cpu')})\n")
    md.append("\n" + provenance_markdown(provenance, mixed, mixed_labels(provenance, ("code_digest",))))
    scratch = scratch_counts(records)
    if scratch:
        md.append("\n" + scratch_markdown(scratch, list(library)))
        write_scratch_csv(scratch, out / f"{name}_scratch.csv")
    grasps = grasp_rows(records, library)
    if grasps:
        md.append("\n" + grasp_markdown(grasps))
    islands = islands_rows(records, library, scratch)
    for policy in sorted({r["policy"] for r in islands}):
        md.append("\n" + islands_markdown(islands, policy))
    if islands:
        write_islands_csv(islands, out / f"{name}_islands.csv")
    csv_path = out / f"{name}_table.csv"
    if csv_path.exists():
        csv_path.unlink()
    for same, title in ((False, "Table I (cross-object pairs)"), (True, "Same-object pairs (H4: plate ↔ shelf)")):
        rows = switch_table(records, library, same)
        if rows:
            md.append("\n" + table_markdown(rows, title))
            write_csv(rows, csv_path, "same_object" if same else "cross_object")
        elif any(r["spec"]["kind"] == "switch" for r in records):
            md.append(f"\n### {title}\n\nNo trials of these pairs in this file.\n")
    targets = per_target_rows(records, library, scratch)
    if targets:
        md.append("\n" + per_target_markdown(targets))
    envelope = envelope_rows(records)
    if envelope:
        md.append("\n" + envelope_markdown(envelope))
    figs = []
    handoffs = handoff_groups(records)
    if handoffs:
        md.append("\n" + handoff_markdown(handoffs))
        if handoff_plot(handoffs, out / f"{name}_handoff.png", stamp):
            figs.append(f"{name}_handoff.png")
    if per_target_plot(records, out / f"{name}_per_target.png", stamp):
        figs.append(f"{name}_per_target.png")
    threshold = load_eval_config().diagnostics.escape_threshold
    esc = escape_map_plot(records, library, threshold, out / f"{name}_escape_map.png", stamp)
    if esc:
        figs.append(f"{name}_escape_map.png")
        md.append("\n### Escape map\n\n| policy | source | step | " + " | ".join(library) + " | |F(s)| behav. | |F(s)| geom. |\n|"
                  + "---|" * (len(library) + 5) + "\n")
        for r in esc:
            md.append(f"| {r['policy']} | {r['source']} | {r['step']} | " + " | ".join(
                MISSING if v != v else f"{100 * v:.0f}" for v in r["rates"].values())
                + f" | {r['F_behavioural']} | {r['F_geometric_mean']:.2f} |\n")
    tol = tolerance_plot(records, out / f"{name}_tolerance.png", stamp)
    if tol:
        figs.append(f"{name}_tolerance.png")
    if gate_plot(records, out / f"{name}_gate.png", stamp):
        figs.append(f"{name}_gate.png")
        from causeway_core.eval.diagnostics import choose_write_site

        for label in sorted({r["spec"]["policy"] for r in records if r["spec"]["kind"] == "gate"}):
            c = choose_write_site(records, label)
            md.append(f"\n### Write site from data ({label})\n\nChosen: `{c['write_site']}` — {c['criterion']}; "
                      f"{c['n_gated_states']} gated states of {c['n_gate_trials']}"
                      + (f" ({c['fallback']})" if c["fallback"] else "") + ".\n")
    if figs:
        md.append("\n### Figures\n\n" + "".join(f"![{f}]({f})\n" for f in figs))
    md_path = out / f"{name}.md"
    md_path.write_text("".join(md))
    return md_path


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="causeway report", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", help="JSONL results file written by causeway eval")
    ap.add_argument("--out", default=None, help="output folder (default: beside the results file)")
    ap.add_argument("--allow-mixed", action="store_true",
                    help="pool trials of one label made with different bundles or code (the report says so)")
    args = ap.parse_args(argv)
    out = args.out or str(Path(args.results).parent)
    path = build_report(args.results, out, "causeway report " + " ".join(argv), allow_mixed=args.allow_mixed)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
