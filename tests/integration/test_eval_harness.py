"""The evaluation harness end to end on a TINY sweep: switch and from-scratch
trials → one JSONL → resume → report (from-scratch table, islands table, Table I), the from-scratch
trials in a process where rclpy cannot be imported, and identical numbers on the local-process
and Ray backends for the same seeds.

The policy is a development bundle holding an UNTRAINED SimVLA (real LeRobot-registered class,
random weights): the numbers mean nothing; the test checks the machinery, not the method.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.sim, pytest.mark.e2e]

TINY = ["--initial-states", "1", "--rollouts", "1", "--render-size", "32", "--target-horizon", "12",
        "--source-horizon", "70", "--backend", "serial"]


@pytest.fixture(scope="module")
def dev_bundle(tmp_path_factory):
    from causeway_core.eval.demos import make_dev_bundle

    return make_dev_bundle(tmp_path_factory.mktemp("bundle") / "flow", head="flow", init_indices=range(3),
                           image_size=32)


def _strip(result: dict) -> dict:
    return {k: v for k, v in result.items() if k != "wall_s"}


def _no_ros_env(tmp_path: Path) -> dict:
    """Environment in which ``import rclpy`` fails (the lead's sweep machine has no ROS)."""
    poison = tmp_path / "no_ros" / "rclpy"
    poison.mkdir(parents=True)
    (poison / "__init__.py").write_text("raise ImportError('rclpy is not installed here (test)')\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(poison.parent), env.get("PYTHONPATH", "")])
    return env


def test_tiny_sweep_resume_and_report(dev_bundle, tmp_path, capsys):
    from causeway_core.eval.cli import main as eval_main
    from causeway_core.eval.report import main as report_main
    from causeway_core.eval.trials import ResultsFile

    results = tmp_path / "tiny.jsonl"
    args = ["run", "--bundle", str(dev_bundle), "--label", "dev", "--results", str(results),
            "--pairs", "button:plate,plate:shelf", "--timings", "30",
            "--methods", "bare,causeway,cpg,caa,action,placement,servo_single,servo_wrist_first", *TINY]
    assert eval_main(args) == 0
    records = list(ResultsFile(results).records())
    assert len(records) == 2 * 8
    for r in records:
        assert "error" not in r["result"], r["result"]
        assert r["result"]["switch_step"] == 30
        assert r["result"]["dev_untrained"] is True
        assert r["result"]["torch_threads"] == 1
        assert r["result"]["n_action_steps"] == 8  # the dev bundle's config.json (eval.yaml: null)
    by_method = {r["spec"]["method"]: r["result"] for r in records if r["spec"]["source"] == "button"}
    # the causeway controller engages the schedule; bare never writes; references act at the switch
    assert by_method["causeway"]["engaged"] and by_method["causeway"]["first_phase"] is not None
    trace, steps = by_method["causeway"]["phase_trace"], by_method["causeway"]["phase_steps"]
    assert trace[0] == [0, by_method["causeway"]["first_phase"]]
    ends = [start for start, _ in trace[1:]] + [sum(steps.values())]  # run lengths add up to the counts
    lengths = Counter()
    for (start, phase), end in zip(trace, ends):
        lengths[phase] += end - start
    assert dict(lengths) == steps
    assert by_method["bare"]["write_plans"] == 0 and not by_method["bare"]["engaged"]
    assert by_method["action"]["mean_write_norm"] == 0.0  # residual on actions, no representation write
    assert by_method["placement"]["reference"]["ik_converged"]
    assert by_method["servo_single"]["reference"]["servo_steps"] >= 1

    size = results.stat().st_size
    assert eval_main(args) == 0  # resume: every trial already finished, nothing appended
    assert results.stat().st_size == size

    # from-scratch trials into the same file, in a process that cannot import rclpy
    scratch = ["scratch", "--bundle", str(dev_bundle), "--label", "dev", "--results", str(results),
               "--tasks", "button,plate", *TINY]
    proc = subprocess.run([sys.executable, "-m", "causeway_core.cli", "eval", *scratch], cwd=REPO,
                          env=_no_ros_env(tmp_path), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 trials: scratch 2" in proc.stdout
    scratch_recs = [r for r in ResultsFile(results).records() if r["spec"]["kind"] == "scratch"]
    assert sorted(r["spec"]["target"] for r in scratch_recs) == ["button", "plate"]
    for r in scratch_recs:
        assert "error" not in r["result"], r["result"]
        assert r["result"]["success"] or r["result"]["steps"] == 12  # the from-scratch horizon
        assert r["result"]["n_action_steps"] == 8

    # --n-action-steps overrides the bundle's re-planning period: 12 steps at 3 per chunk = 4 plans (2 at 8)
    replanned = tmp_path / "replanned.jsonl"
    assert eval_main(["scratch", "--bundle", str(dev_bundle), "--label", "dev", "--results", str(replanned),
                      "--tasks", "button", "--n-action-steps", "3", *TINY]) == 0
    (rec,) = ResultsFile(replanned).records()
    assert rec["result"]["n_action_steps"] == 3
    assert rec["result"]["plans"] == -(-rec["result"]["steps"] // 3)
    assert [r["result"]["plans"] for r in scratch_recs] == [-(-r["result"]["steps"] // 8) for r in scratch_recs]
    capsys.readouterr()
    assert eval_main(["scratch", "--bundle", str(dev_bundle), "--label", "dev", "--results", str(tmp_path / "x.jsonl"),
                      "--tasks", "button", "--n-action-steps", "17", *TINY]) == 2  # > the dev bundle's 16 per chunk
    assert "n_action_steps must be 0 (the bundle's, 8) or an integer in [1, chunk length 16], got 17" in capsys.readouterr().err

    out = tmp_path / "report"
    assert report_main([str(results), "--out", str(out)]) == 0
    md = (out / "tiny.md").read_text()
    assert "UNTRAINED" in md and "Table I (cross-object pairs)" in md and "Same-object pairs" in md
    assert "### Provenance" in md and "State at handoff" in md and "### Per target" in md
    for method in ("bare", "causeway", "cpg", "caa", "action", "placement"):
        assert f"| dev | {method} |" in md
    # from-scratch row: button and plate measured (n=1), shelf and corn missing
    scratch_section = md[md.index("### From-scratch success"):]
    row = next(line for line in scratch_section.splitlines() if line.startswith("| dev |") and line.count("|") == 6)
    cells = [c.strip() for c in row.strip("|").split("|")][1:]
    assert [c.endswith("(n=1)") for c in cells] == [True, True, False, False] and cells[2:] == ["–", "–"]
    # islands: button → plate has its step-30 bare trial and ρ_plate, nothing at 60 / after
    isl = next(line for line in md.splitlines() if line.startswith("| button → plate |"))
    cells = [c.strip() for c in isl.strip("|").split("|")][1:]
    assert cells[0].endswith("(n=1)") and cells[1:4] == ["–", "–", "–"] and cells[4].endswith("(n=1)")
    csv_lines = (out / "tiny_table.csv").read_text().splitlines()
    assert csv_lines[0].startswith("block,policy,method,metric")
    assert (out / "tiny_scratch.csv").read_text().splitlines()[0].startswith("policy,task,k,n")
    assert (out / "tiny_per_target.png").stat().st_size > 1000


def test_full_suite_expands_to_every_trial_and_dry_run_writes_nothing(tmp_path, capsys):
    from causeway_core.eval.cli import main as eval_main
    from causeway_core.eval.config import load_eval_config
    from causeway_core.tasks import load_task_library

    cfg, n_tasks = load_eval_config(), len(load_task_library())
    p = cfg.protocol
    per_cell = p.n_initial_states * p.rollouts
    expected = n_tasks * per_cell + n_tasks * (n_tasks - 1) * len(p.timings) * per_cell * len(cfg.methods)
    assert expected == 7008  # 4 tasks, 3 timings, 8 states, 3 rollouts, 8 methods: what the docs quote
    results = tmp_path / "full.jsonl"
    base = ["run", "--bundle", str(tmp_path / "no-bundle"), "--label", "flow", "--results", str(results)]
    assert eval_main([*base, "--suite", "full", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"{expected} trials: scratch {n_tasks * per_cell}; switch {expected - n_tasks * per_cell}" in out
    assert not results.exists() and not Path(str(results) + ".meta.jsonl").exists()
    with pytest.raises(SystemExit, match="--suite full"):
        eval_main([*base, "--suite", "full", "--methods", "bare"])
    with pytest.raises(SystemExit, match="no such folder"):
        eval_main([*base, "--pairs", "button:plate", "--methods", "bare"])
    # a bundle that cannot load stops the sweep at once (no error record per trial); the device
    # string reaches the worker's context as given
    (tmp_path / "no-bundle").mkdir()
    assert eval_main(["scratch", *base[1:], "--backend", "serial", "--device", "cuda:1"]) == 2
    assert "device cuda:1): FileNotFoundError" in capsys.readouterr().err
    assert not results.exists()


def test_committed_results_still_render(tmp_path):
    """docs/results/flow_switch.jsonl (written before scratch trials existed) renders, with gaps as –."""
    from causeway_core.eval.report import build_report

    md = build_report(REPO / "docs/results/flow_switch.jsonl", tmp_path).read_text()
    assert "| flow | bare | 0.0 [0, 24] (n=12) | 0.0 [0, 24] (n=12) | – |" in md
    assert "| plate → button | 0.0 [0, 49] (n=4) | 0.0 [0, 49] (n=4) | – | – | – |" in md
    assert "| button → plate | – | – | – | – | – |" in md


def test_errored_trial_runs_again_and_the_newer_result_counts(tmp_path):
    from causeway_core.eval.trials import ResultsFile, TrialSpec

    f = ResultsFile(tmp_path / "r.jsonl")
    a = TrialSpec("scratch", "p", "bare", None, "plate", "scratch", 0, 0)
    f.append(a, {"error": "RuntimeError: boom"})
    assert f.pending([a]) == [a]
    f.append(a, {"success": True})
    assert f.pending([a]) == [] and [r["result"] for r in f.latest()] == [{"success": True}]


def test_torn_last_line_is_skipped_and_repaired(tmp_path):
    from causeway_core.eval.trials import ResultsFile, TrialSpec

    f = ResultsFile(tmp_path / "r.jsonl")
    a = TrialSpec("switch", "p", "bare", "button", "plate", "30", 0, 0)
    b = TrialSpec("switch", "p", "bare", "button", "plate", "30", 0, 1)
    f.append(a, {"success": True})
    with open(f.path, "a") as fh:
        fh.write('{"trial_id": "torn')  # crash mid-write
    with pytest.warns(UserWarning, match="unparseable"):
        assert f.pending([a, b]) == [b]
    f.append(b, {"success": False})
    with pytest.warns(UserWarning):
        assert [r["trial_id"] for r in f.records()] == [a.trial_id, b.trial_id]


def test_trial_seed_shared_across_methods_and_ids_distinct():
    from causeway_core.eval.trials import TrialSpec

    a = TrialSpec("switch", "p", "bare", "button", "plate", "30", 0, 0)
    c = TrialSpec("switch", "p", "causeway", "button", "plate", "30", 0, 0)
    assert a.seed == c.seed and a.trial_id != c.trial_id
    with pytest.raises(ValueError, match="timing"):
        TrialSpec("switch", "p", "bare", "button", "plate", "45", 0, 0)
    with pytest.raises(ValueError, match="method"):
        TrialSpec("switch", "p", "magic", "button", "plate", "30", 0, 0)


def test_wilson_known_values():
    from causeway_core.eval.report import wilson

    p, lo, hi = wilson(0, 10)
    assert p == 0 and lo == 0 and hi == pytest.approx(0.2775, abs=1e-4)
    p, lo, hi = wilson(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)


def test_grasp_table_groups_scratch_trials_by_outcome_and_takes_medians_over_the_grasped():
    from causeway_core.eval.report import grasp_markdown, grasp_rows
    from causeway_core.tasks import load_task_library

    def rec(task, success, grasp_step=40, height=-0.007, held=80, lift=0.17, closure=1.0, policy="flow"):
        res = {"success": success, "steps": 120, "grasp_step": grasp_step, "grasp_tcp_height_m": height,
               "held_steps": held, "lift_m": lift, "closure_command_held": closure}
        return {"spec": {"kind": "scratch", "policy": policy, "target": task}, "result": res}

    records = [rec("plate", True), rec("plate", True, height=-0.009),
               rec("plate", False, height=0.004, held=20, lift=0.05, closure=0.4),
               rec("plate", False, height=0.002, held=30, lift=0.07, closure=0.6),
               rec("plate", False, grasp_step=None, held=0, lift=0.0, closure=None),  # never grasped
               rec("button", True, grasp_step=None),  # no grasp task
               {"spec": {"kind": "scratch", "policy": "flow", "target": "shelf"}, "result": {"success": False}}]
    rows = {(r["task"], r["outcome"]): r for r in grasp_rows(records, load_task_library())}
    assert set(rows) == {("plate", "success"), ("plate", "failure")}  # the record without grasp fields is left out
    ok, bad = rows[("plate", "success")], rows[("plate", "failure")]
    assert (ok["n"], ok["grasped"]) == (2, 2) and ok["grasp_tcp_height_mm"] == pytest.approx(-8.0)
    assert (bad["n"], bad["grasped"]) == (3, 2)
    assert bad["grasp_tcp_height_mm"] == pytest.approx(3.0) and bad["held_steps"] == 25
    assert bad["lift_mm"] == pytest.approx(60.0) and bad["closure_command_held"] == pytest.approx(0.5)
    assert "| flow | plate | failure | 3 | 2 | 3.0 | 25 | 60 | 0.50 |" in grasp_markdown(list(rows.values()))


def test_eval_config_rejects_unknown_method():
    from causeway_core.config import ConfigError
    from causeway_core.eval.config import eval_config_from_mapping

    with pytest.raises(ConfigError, match="unknown method"):
        eval_config_from_mapping({"methods": ["bare", "teleport"]})


@pytest.mark.slow
def test_local_and_ray_backends_give_identical_numbers(dev_bundle):
    import dataclasses

    from causeway_core.eval.backends import run_trials
    from causeway_core.eval.config import RenderConfig, load_eval_config, with_overrides
    from causeway_core.eval.context import ContextSpec
    from causeway_core.eval.trials import TrialSpec

    cfg = dataclasses.replace(with_overrides(load_eval_config(), target_horizon=12, source_horizon=70),
                              render=RenderConfig(size=32))
    ctx = ContextSpec(str(dev_bundle), "dev", cfg)
    specs = [TrialSpec("switch", "dev", "causeway", "button", "corn", "30", 0, 0),
             TrialSpec("switch", "dev", "bare", "corn", "button", "30", 0, 1),
             TrialSpec("scratch", "dev", "bare", None, "corn", "scratch", 1, 0)]
    out = {}
    for backend in ("local", "ray"):
        got = {}
        run_trials(ctx, specs, lambda s, r: got.__setitem__(s.trial_id, _strip(r)), backend=backend, workers=2)
        out[backend] = got
    assert set(out["local"]) == {s.trial_id for s in specs}
    for tid in out["local"]:
        assert "error" not in out["local"][tid], out["local"][tid]
        assert out["local"][tid]["torch_threads"] == 1  # one thread per worker process
        assert json.dumps(out["local"][tid], sort_keys=True) == json.dumps(out["ray"][tid], sort_keys=True)


def test_gate_command_writes_the_curve_and_the_site(dev_bundle, tmp_path):
    from causeway_core.eval.cli import main as eval_main

    results, site = tmp_path / "gate.jsonl", tmp_path / "site.yaml"
    args = ["gate", "--bundle", str(dev_bundle), "--label", "dev", "--results", str(results),
            "--pairs", "plate:button", "--site-out", str(site), *TINY]
    assert eval_main(args) == 0
    curve = json.loads((tmp_path / "gate_curve.json").read_text())
    assert curve["policy"] == "dev" and curve["n_trials"] == 7 and curve["bins"]
    assert (tmp_path / "gate_curve.png").stat().st_size > 200 and (tmp_path / "gate_curve.csv").is_file()
    assert "adapter_options" in site.read_text()
