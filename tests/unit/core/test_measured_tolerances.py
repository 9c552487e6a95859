"""A head's S_B(g) tolerances read off its tolerance sweep (eval.tolerances), written into a
bundle and loaded with it in place of the defaults (bundle.with_measured_tolerances)."""

from __future__ import annotations

import shutil

import pytest
import yaml

from causeway_core.eval.tolerances import measured_tolerances
from causeway_core.eval.trials import TrialSpec
from causeway_core.paths import REPO_ROOT


def _records(rates: dict[str, dict[float, float]], n: int = 10) -> list[dict]:
    out = []
    for comp, by_offset in rates.items():
        for offset, rate in by_offset.items():
            for k in range(n):
                spec = TrialSpec("tolerance", "head", "bare", None, "plate", "placed", k, 0,
                                 (("component", comp), ("offset", offset)))
                out.append({"spec": spec.to_dict(), "result": {"success": k < round(rate * n)}})
    return out


SWEEP = {
    "position": {-0.06: 0.2, -0.03: 0.9, 0.0: 1.0, 0.03: 0.7, 0.06: 0.9},   # + side: 0.03 fails, so 0.06 cannot count
    "approach": {-30: 0.9, -20: 1.0, 0.0: 1.0, 20: 1.0, 30: 0.95},
    "roll": {-0.3: 0.0, -0.15: 0.5, 0.0: 1.0, 0.25: 1.0, 0.5: 0.8},
}


def test_each_side_is_the_largest_contiguous_tolerated_offset():
    m = measured_tolerances(_records(SWEEP), "head")
    assert m["reference_level"] == 1.0 and m["reference_trials"] == 30
    assert m["position_m"] == 0.015  # + side tolerates nothing: half its smallest probe (and the smaller side wins)
    assert m["resolved"]["position+"] is False and m["resolved"]["position-"] is True
    assert m["approach_axis_deg"] == 30 and m["roll_positive_rad"] == 0.25
    assert m["roll_negative_rad"] == 0.075 and m["resolved"]["roll-"] is False


def test_no_successful_placement_at_t_star_is_an_error():
    zero = {c: {x: (0.0 if x == 0 else 1.0) for x in v} for c, v in SWEEP.items()}
    with pytest.raises(ValueError, match="reference level 0"):
        measured_tolerances(_records(zero), "head")
    with pytest.raises(ValueError, match="no tolerance trials of 'other'"):
        measured_tolerances(_records(SWEEP), "other")


@pytest.mark.models
def test_measured_tolerances_travel_with_the_bundle(tmp_path):
    pytest.importorskip("lerobot")
    from causeway_core.bundle import with_measured_tolerances
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.eval.tolerances import write_measured_tolerances
    from causeway_core.eval.trials import ResultsFile

    bundle = tmp_path / "flow"
    shutil.copytree(REPO_ROOT / "checkpoints" / "sim" / "flow", bundle)
    results = ResultsFile(tmp_path / "tol.jsonl")
    for r in _records({**SWEEP, "position": {-0.04: 1.0, -0.02: 1.0, 0.0: 1.0, 0.02: 1.0, 0.04: 0.5}}):
        results.append(TrialSpec.from_dict(r["spec"]), r["result"])
    write_measured_tolerances(bundle, results.path, "head")
    basin, nb = with_measured_tolerances(bundle, load_basin_config())
    assert basin.tolerances.position_m == 0.02 and nb.position_m == 0.02 and nb.approach_axis_deg == 30
    stored = yaml.safe_load((bundle / "reentry" / "tolerances.yaml").read_text())
    assert stored["label"] == "head" and stored["results"] == str(results.path)
    from causeway_core.bundle import PolicyBundle

    schedule = PolicyBundle(bundle, None, None, None, "flow", 4, basin, nb).schedule_config(load_schedule_config())
    assert schedule.neighbourhood == nb
