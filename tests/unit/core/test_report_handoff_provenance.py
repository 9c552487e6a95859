"""causeway report: the handoff-state section (completed vs failed) and the provenance rule — a
label whose trials come from different bundles or code is refused unless --allow-mixed."""

from __future__ import annotations

import json

import pytest

from causeway_core.eval.report import build_report
from causeway_core.eval.trials import ResultsFile, TrialSpec


def _state(pos_mm: float, at: str = "handoff") -> dict:
    return {"at": at, "step": 40, "steps_left": 210, "target_phase": "open", "position_error_mm": pos_mm,
            "approach_error_deg": 3.0, "roll_rad": 0.1, "gripper_closure": 0.0, "held": None,
            "state_z": [0.5] * 8, "max_abs_state_z": 0.5, "tcp_speed_mps": 0.02, "tcp_angular_speed_radps": 0.1,
            "max_joint_speed_radps": 0.2, "object_displacement_m": {"bowl": 0.004, "corn": 0.0}}


def _write(path, rows):
    f = ResultsFile(path)
    for k, (success, pos_mm, digest) in enumerate(rows):
        spec = TrialSpec("switch", "flow", "causeway", "plate", "button", "30", k, 0)
        f.append(spec, {"success": success, "reached": True, "handoff_state": _state(pos_mm),
                        "bundle_digest": digest, "code_digest": "c0de", "target_rule": ["visited-medoid-v2"]})


def test_handoff_section_splits_completed_from_failed(tmp_path):
    _write(tmp_path / "r.jsonl", [(True, 5.0, "b1"), (True, 7.0, "b1"), (False, 41.0, "b1")])
    md = build_report(tmp_path / "r.jsonl", tmp_path).read_text()
    assert "| flow | causeway | handoff | completed | 2 | 6.00 | 3.00 | 0.10 | 0.00 | 0.50 | 20.00 | 0.20 | 4.00 | 210.00 |" in md
    assert "| flow | causeway | handoff | failed | 1 | 41.00 |" in md
    assert "| flow | b1 | c0de | visited-medoid-v2 | 3 |" in md
    assert (tmp_path / "r_handoff.png").stat().st_size > 0


def test_a_label_mixing_bundles_is_refused_unless_allowed(tmp_path):
    _write(tmp_path / "r.jsonl", [(True, 5.0, "b1"), (False, 41.0, "b2")])
    with pytest.raises(SystemExit, match="flow come from more than one bundle"):
        build_report(tmp_path / "r.jsonl", tmp_path)
    md = build_report(tmp_path / "r.jsonl", tmp_path, allow_mixed=True).read_text()
    assert "**Mixed bundles** under flow" in md and "| flow | b2 |" in md


def test_mixed_code_versions_are_pooled_and_said(tmp_path):
    _write(tmp_path / "r.jsonl", [(True, 5.0, "b1")])
    spec = TrialSpec("switch", "flow", "causeway", "plate", "button", "30", 7, 0)
    ResultsFile(tmp_path / "r.jsonl").append(spec, {"success": False, "reached": False, "bundle_digest": "b1",
                                                    "code_digest": "newer", "target_rule": ["visited-medoid-v2"]})
    md = build_report(tmp_path / "r.jsonl", tmp_path).read_text()
    assert "**Mixed code versions** under flow" in md and "| flow | b1 | newer |" in md


def test_old_records_without_provenance_say_so(tmp_path):
    spec = TrialSpec("switch", "flow", "bare", "plate", "button", "30", 0, 0)
    (tmp_path / "r.jsonl").write_text(json.dumps({"trial_id": spec.trial_id, "spec": spec.to_dict(),
                                                  "result": {"success": False, "reached": False}}) + "\n")
    md = build_report(tmp_path / "r.jsonl", tmp_path).read_text()
    assert "| flow | unrecorded | unrecorded | unrecorded | 1 |" in md and "State at handoff" not in md


def test_per_target_table_sets_placement_against_rho_b(tmp_path):
    f = ResultsFile(tmp_path / "r.jsonl")
    prov = {"bundle_digest": "b1", "code_digest": "c0de", "target_rule": ["visited-medoid-v2"]}
    for k in range(4):  # rho_button = 4/4; placement into the button at step 30: 3/4
        f.append(TrialSpec("scratch", "flow", "bare", None, "button", "scratch", k, 0), {"success": True, **prov})
        f.append(TrialSpec("switch", "flow", "placement", "corn", "button", "30", k, 0),
                 {"success": k < 3, "reached": True, **prov})
    md = build_report(tmp_path / "r.jsonl", tmp_path).read_text()
    assert "| flow | button | placement | 3/4 | – | – | 3/4 | 100.0 [51, 100] (n=4) | 0.75 / – |" in md


def test_the_envelope_section_counts_holds_and_rate_limits_and_names_older_records(tmp_path):
    f = ResultsFile(tmp_path / "r.jsonl")
    base = {"success": False, "reached": False, "bundle_digest": "b1", "code_digest": "c0de",
            "target_rule": ["visited-medoid-v2"]}
    f.append(TrialSpec("switch", "flow", "causeway", "plate", "button", "30", 0, 0),
             {**base, "envelope_holds": {"tcp_step": 2, "ik_failed": 1}, "rate_limited": 4})
    f.append(TrialSpec("switch", "flow", "causeway", "plate", "button", "30", 1, 0),
             {**base, "envelope_holds": {}, "rate_limited": 0})
    f.append(TrialSpec("switch", "flow", "causeway", "plate", "button", "30", 2, 0), base)  # an older harness
    md = build_report(tmp_path / "r.jsonl", tmp_path).read_text()
    assert "| switch | causeway | 3 | 1 | ik_failed 1, tcp_step 2 | 4 | 1 |" in md
