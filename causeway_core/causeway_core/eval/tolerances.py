"""The entry-basin tolerances a head really has, from its tolerance sweep (paper Sec. III-B,
"Tolerance bands of the basin", Fig. 2).

The paper places the hand on the demonstrated approach, perturbs one component of ξ at a time and
reads off how far each may move before success leaves the reference level; its bands (position
30 mm, approach ±20°, roll +0.5/−0.15 rad) are *its* policies'. This module applies the same
reading, one fixed rule for every head, to ``causeway eval tolerance`` records:

* reference level ρ₀ = success of the unperturbed placements at T* (every component's zero
  offset, all tasks pooled);
* a probed offset is **tolerated** when its success (all tasks pooled) is at least
  ``level`` · ρ₀ (0.9: the Placement premise's 0.9 ρ_B);
* per component and side, the tolerance is the largest probed offset such that it and every
  smaller probed offset on that side are tolerated; with none tolerated, half the smallest probed
  offset (the band is below the sweep's resolution, and says so in ``resolved``).

Position and approach are radii in S_B(g) (|Δx| ≤ position_m, angle ≤ approach_axis), so each
takes the smaller of its two sides; roll keeps its sides (roll_positive / roll_negative). The
handoff neighbourhood takes the same position and approach bands. ``causeway eval
measure-tolerances --bundle BUNDLE --results RESULTS --label LABEL`` writes the result into the bundle
(:func:`causeway_core.reentry.save_tolerances`), which then loads with it in place of basin.yaml's
and schedule.yaml's defaults.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

#: Fraction of the reference level a perturbed placement must keep to count as tolerated.
LEVEL = 0.9


def success_by_offset(records: list[dict], label: str) -> dict[str, dict[float, tuple[int, int]]]:
    """{component: {offset: (successes, trials)}} of one label's tolerance trials, tasks pooled."""
    acc: dict[str, dict[float, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    for r in records:
        s, res = r["spec"], r["result"]
        if s["kind"] != "tolerance" or s["policy"] != label or "error" in res:
            continue
        a = acc[s["probe"]["component"]][float(s["probe"]["offset"])]
        a[0] += int(res["success"])
        a[1] += 1
    return {c: {x: (k, n) for x, (k, n) in sorted(v.items())} for c, v in acc.items()}


def _side(rates: dict[float, float], sign: int, floor: float) -> tuple[float, bool]:
    """Largest contiguous tolerated offset on one side (magnitude), and whether any was."""
    offsets = sorted((x for x in rates if x * sign > 0), key=abs)
    if not offsets:
        raise ValueError(f"the sweep probed no offset on the {'positive' if sign > 0 else 'negative'} side")
    best = None
    for x in offsets:
        if rates[x] < floor:
            break
        best = abs(x)
    return (best, True) if best is not None else (abs(offsets[0]) / 2, False)


def measured_tolerances(records: list[dict], label: str, level: float = LEVEL) -> dict[str, Any]:
    """The rule of the module docstring; returns the bands, ρ₀ and what each side rests on."""
    table = success_by_offset(records, label)
    missing = [c for c in ("position", "approach", "roll") if c not in table]
    if missing:
        raise ValueError(f"no tolerance trials of {label!r} for {missing} (run causeway eval tolerance)")
    zero = [table[c][0.0] for c in ("position", "approach", "roll") if 0.0 in table[c]]
    k0, n0 = sum(k for k, _ in zero), sum(n for _, n in zero)
    if n0 == 0 or k0 == 0:
        raise ValueError(f"{label!r}: no successful unperturbed placement at T* (reference level 0): "
                         "T* is outside this head's basin, no tolerance can be read off")
    rho0 = k0 / n0
    rates = {c: {x: k / n for x, (k, n) in v.items() if n} for c, v in table.items()}
    floor = level * rho0
    sides = {(c, s): _side(rates[c], s, floor) for c in ("position", "approach", "roll") for s in (1, -1)}
    position = min(sides[("position", 1)][0], sides[("position", -1)][0])
    approach = min(sides[("approach", 1)][0], sides[("approach", -1)][0])
    return {
        "label": label,
        "reference_level": rho0,
        "reference_trials": n0,
        "level": level,
        "position_m": position,
        "approach_axis_deg": approach,
        "roll_positive_rad": sides[("roll", 1)][0],
        "roll_negative_rad": sides[("roll", -1)][0],
        "resolved": {f"{c}{'+' if s > 0 else '-'}": ok for (c, s), (_, ok) in sides.items()},
        "success": {c: {str(x): list(kn) for x, kn in v.items()} for c, v in table.items()},
    }


def write_measured_tolerances(path: str | Path, results: str | Path, label: str) -> dict:
    """Measure the head's S_B(g) tolerances from a tolerance sweep of it (``causeway eval
    tolerance``; :func:`causeway_core.eval.tolerances.measured_tolerances`), write them into the
    bundle and re-make T* with them (the rule's metric and support use the tolerances)."""
    from causeway_core.bundle import retarget_bundle
    from causeway_core.eval.trials import ResultsFile
    from causeway_core.reentry import TOLERANCES_FILE, save_tolerances

    measured = measured_tolerances(ResultsFile(results).latest(), label)
    folder = Path(path) / "reentry"
    previous = (folder / TOLERANCES_FILE).read_bytes() if (folder / TOLERANCES_FILE).is_file() else None
    save_tolerances(folder, {**measured, "results": str(results)})
    try:
        retarget_bundle(path)
    except Exception:
        if previous is None:
            (folder / TOLERANCES_FILE).unlink()
        else:
            (folder / TOLERANCES_FILE).write_bytes(previous)
        raise
    return measured


__all__ = ["LEVEL", "measured_tolerances", "success_by_offset", "write_measured_tolerances"]
