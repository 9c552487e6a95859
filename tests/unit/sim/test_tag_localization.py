"""The tag localizer against the MuJoCo twin's ground truth (bench/tag_localization.py): the
camera pose from the reference tags, and every object over the 8 initial states of the 4 task
families and along the scripted expert's runs (the arm crossing the view, objects carried),
within issue 30's targets at the 1600 px localization stream."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sim, pytest.mark.slow]

BENCH = Path(__file__).resolve().parents[3] / "bench" / "tag_localization.py"


@pytest.fixture(scope="module")
def report():
    spec = importlib.util.spec_from_file_location("tag_localization", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.measure(size=1600, every=5)


def test_the_camera_pose_from_the_reference_tags(report):
    c = report["calibration"]
    assert len(c["tags"]) == 6, c  # every reference tag in view
    assert c["position_mm"] < 3.0 and c["rotation_deg"] < 0.2 and c["rms_px"] < 0.5, c


def test_every_object_in_every_initial_state_within_the_targets(report):
    for name, s in report["static"].items():
        assert s["missed"] == 0, (name, s)  # the arm at home hides no tag
        assert s["position_mm"]["median"] <= 5.0 and s["position_mm"]["max"] <= 15.0, (name, s)
        assert s["yaw_deg"]["max"] <= 3.0, (name, s)


def test_while_the_arm_moves_measured_poses_stay_within_the_targets(report):
    for name, s in report["moving"].items():
        assert s["position_mm"]["n"] > 0, name
        assert s["position_mm"]["median"] <= 5.0 and s["position_mm"]["max"] <= 15.0, (name, s)
        assert s["yaw_deg"]["max"] <= 3.0, (name, s)


def test_the_harness_tag_source_steers_by_the_localizers_poses():
    """eval.objects.TagObjects (``causeway eval run --objects tags``): after a reset every object has
    the localizer's pose, within 5 mm of the sim's; between frames the last poses hold."""
    import numpy as np

    from causeway_core.eval.objects import TagObjects
    from sim_bridge.world import SimWorld

    world = SimWorld(render=False)
    try:
        tags = TagObjects(world, every=5)
        wobs = world.reset("corn", 2, 0, render=False)
        tags.reset()
        got = tags.positions(wobs)
        assert set(got) == set(wobs["objects"])
        for name, p in got.items():
            assert np.linalg.norm(p - wobs["objects"][name][0]) < 0.005, name
        wobs["step"] += 1  # one step later: no new frame, the same poses
        assert all(np.array_equal(got[n], p) for n, p in tags.positions(wobs).items())
    finally:
        world.close()
