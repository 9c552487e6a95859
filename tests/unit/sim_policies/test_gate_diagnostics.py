"""Gate diagnostics (paper Sec. III-E, Fig. 4): distance, binning, relative-to-start, site choice
(pure functions on synthetic records), and one gate trial on UNTRAINED dev bundles (the numbers
mean nothing; the test checks what is measured: one trajectory of A shared by every B, the same
noise for ℓ_A and ℓ_B, an exactly zero noise floor for the noiseless parallel head, and the
curve files)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from causeway_core.eval import diagnostics as dg


# ----------------------------------------------------------------------------- pure functions
def test_hand_object_distance_is_tcp_to_source_object_in_world_frame():
    from causeway_core.tasks import load_task_library

    lib = load_task_library()
    objects = {"bowl": np.array([0.5, 0.1, 0.05]), "corn": np.array([0.4, -0.2, 0.03]),
               "button": np.array([0.45, 0.25, 0.06])}
    obj, d = dg.hand_object_distance([0.5, 0.1, 0.35], objects, lib, "plate")
    assert obj == "bowl" and d == pytest.approx(0.30)
    obj, d = dg.hand_object_distance([0.4, 0.2, 0.03], objects, lib, "corn")
    assert obj == "corn" and d == pytest.approx(0.4)
    with pytest.raises(ValueError, match="no pose for 'button'"):
        dg.hand_object_distance([0, 0, 0], {"bowl": np.zeros(3)}, lib, "button")


def test_distance_bins_half_open_and_last_bin_open_ended():
    edges = (0.0, 0.05, 0.1)
    assert dg.distance_bins([0.0, 0.049, 0.05, 0.0999, 0.1, 3.0], edges) == [0, 0, 1, 1, 2, 2]
    with pytest.raises(ValueError, match="outside"):
        dg.distance_bins([-0.01], edges)
    with pytest.raises(ValueError, match="outside"):
        dg.distance_bins([float("nan")], edges)
    with pytest.raises(ValueError, match="strictly increasing"):
        dg.distance_bins([0.1], (0.0, 0.1, 0.1))


def test_quartiles_skip_non_finite():
    q = dg.quartiles([1.0, 2.0, 3.0, 4.0, 5.0, float("nan"), None])
    assert (q["median"], q["q25"], q["q75"], q["n"]) == (3.0, 2.0, 4.0, 5)
    assert math.isnan(dg.quartiles([None])["median"])


def _rec(a, b, t, k, delta_a, dist, align=(0.1, 0.9), dh=(1.0, 1.0)):
    layers = {f"model.decoder.blocks.{i}": {"delta_h": dh[i], "delta_h_noise": 0.0, "write_alignment": align[i],
                                            "write_response_m": 0.01} for i in range(2)}
    return {"trial_id": f"{a}{b}{t}{k}",
            "spec": {"kind": "gate", "policy": "p", "source": a, "target": b, "timing": str(t), "init_index": k,
                     "rollout": 0, "method": "bare", "probe": {}},
            "result": {"delta_a_m": delta_a, "noise_floor_m": 0.0, "hand_object_m": dist, "layers": layers,
                       "site": ["model.decoder.blocks.1"], "caa": {"alignment": 0.0}}}


def test_relative_to_start_is_per_trajectory():
    recs = [_rec("a", "b", 0, 0, 0.2, 0.3), _rec("a", "b", 30, 0, 0.01, 0.05),
            _rec("a", "b", 0, 1, 0.1, 0.3), _rec("a", "b", 30, 1, 0.05, 0.05), _rec("a", "c", 30, 0, 0.01, 0.05)]
    rel = dg.relative_to_start(recs, lambda r: r["result"]["delta_a_m"])
    assert rel[:4] == pytest.approx([1.0, 0.05, 1.0, 0.5])
    assert math.isnan(rel[4])  # no step-0 record for (a, c, 0, 0)


def test_gate_curve_bins_and_site_choice_at_gated_states():
    recs = [_rec("a", "b", 0, 0, 0.2, 0.32), _rec("a", "b", 30, 0, 0.01, 0.04, align=(0.2, 0.8)),
            _rec("a", "b", 0, 1, 0.1, 0.31), _rec("a", "b", 40, 1, 0.09, 0.04, align=(0.9, -0.5))]
    curve = dg.gate_curve(recs, "p", edges=(0.0, 0.1, 0.3))
    assert [(b["lo_m"], b["n"]) for b in curve["bins"]] == [(0.0, 2), (0.3, 2)]
    near = curve["bins"][0]
    assert near["delta_a_m"]["median"] == pytest.approx(0.05)
    assert near["delta_a_rel"]["median"] == pytest.approx((0.05 + 0.9) / 2)
    assert [(s["step"], s["delta_a_m"]["n"]) for s in curve["by_step"]] == [(0, 2), (30, 1), (40, 1)]
    assert curve["by_step"][0]["delta_a_m"]["median"] == pytest.approx(0.15)
    # only the (k=0, step 30) state is gated (0.05 <= 0.1 of its start); the (k=1, step 40) one is not
    choice = curve["site_choice"]
    assert choice["n_gated_states"] == 1 and choice["fallback"] is None
    assert choice["write_site"] == "model.decoder.blocks.1" and choice["adapter_options"] == {"layers": [1]}
    with pytest.raises(ValueError, match="no finished gate trials"):
        dg.gate_curve(recs, "other")


# ----------------------------------------------------------------------------- on dev bundles
@pytest.fixture(scope="module")
def dev_contexts(tmp_path_factory):
    import dataclasses

    from causeway_core.eval.config import RenderConfig, load_eval_config
    from causeway_core.eval.context import ContextSpec, get_context
    from causeway_core.eval.demos import make_dev_bundle

    root = tmp_path_factory.mktemp("gate")
    config = dataclasses.replace(load_eval_config(), render=RenderConfig(size=32))
    out = {}
    for head in ("parallel", "flow"):
        bundle = make_dev_bundle(root / head, head=head, init_indices=range(3), image_size=32)
        out[head] = get_context(ContextSpec(bundle=str(bundle), label=head, config=config))
    return out


@pytest.mark.sim
@pytest.mark.models
def test_gate_trials_on_one_trajectory_with_fixed_noise(dev_contexts, tmp_path):
    from causeway_core.eval.trials import TrialSpec

    flow = dev_contexts["flow"]
    spec = lambda b, t: TrialSpec("gate", "flow", "bare", "button", b, str(t), 0, 0)  # noqa: E731
    r_plate = dg.run_gate(spec("plate", 10), flow)
    r_corn = dg.run_gate(spec("corn", 10), flow)
    r_start = dg.run_gate(spec("plate", 0), flow)
    # the probe state depends on (A, k, r, t) only: the same point of A's trajectory for every B
    assert r_plate["ee_position"] == r_corn["ee_position"] and r_plate["noise_seeds"] == r_corn["noise_seeds"]
    assert r_plate["ee_position"] != r_start["ee_position"]
    # same noise for ℓ_A in both trials → same ℓ_A chunk; the floor uses another seed (flow has noise)
    assert r_plate["noise_floor_m"] == r_corn["noise_floor_m"] > 0
    assert r_plate["delta_a_m"] != r_corn["delta_a_m"]
    assert r_plate["object"] == "button" and r_plate["hand_object_m"] > 0
    layers = set(r_plate["layers"])
    assert layers == {f"model.decoder.blocks.{i}" for i in range(len(layers))} and len(layers) >= 2
    assert all("write_alignment" in v for v in r_plate["layers"].values())
    assert dg.run_gate(spec("plate", 10), flow) == r_plate  # deterministic

    parallel = dg.run_gate(TrialSpec("gate", "parallel", "bare", "button", "plate", "10", 0, 0),
                           dev_contexts["parallel"])
    assert parallel["noise_floor_m"] == 0.0 and parallel["delta_a_m"] > 0  # no sampler noise, language conditions

    records = [{"trial_id": str(i), "spec": s.to_dict(), "result": r}
               for i, (s, r) in enumerate([(spec("plate", 10), r_plate), (spec("corn", 10), r_corn),
                                           (spec("plate", 0), r_start)])]
    paths = dg.write_gate_curve(dg.gate_curve(records, "flow"), tmp_path / "gate_flow")
    assert [p.suffix for p in paths] == [".json", ".csv", ".png"] and all(p.stat().st_size > 200 for p in paths)


def test_escape_probes_of_one_state_share_the_trajectory(dev_contexts):
    """Escape map (Sec. III-C): every instruction probed at (A, k, r, t) starts from the same state."""
    from causeway_core.eval.trials import TrialSpec

    flow = dev_contexts["flow"]
    spec = lambda ell: TrialSpec("escape", "flow", "bare", "button", ell, "10", 0, 0)  # noqa: E731
    r_plate, r_corn = dg.run_escape(spec("plate"), flow), dg.run_escape(spec("corn"), flow)
    assert r_plate["hand_object_m"] == r_corn["hand_object_m"] > 0
    assert r_plate["executable_set"] == r_corn["executable_set"]
