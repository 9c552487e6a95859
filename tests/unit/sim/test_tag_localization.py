"""The tag localizer against the MuJoCo twin's ground truth (bench/tag_localization.py): the
camera pose from the reference tags, and every object over the 8 initial states of the 4 task
families and along the scripted expert's runs (the arm crossing the view, objects carried),
within issue 30's targets at the 1600 px localization stream; the same from the wrist camera at
800 px, posed by FK and the hand-eye calibration, which must recover the twin's wrist mount."""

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


def test_the_wrist_cameras_mount_from_the_hand_eye_views(report):
    h = report["hand_eye"]
    assert h["views"] == 6 and len(h["tags"]) >= 3, h
    assert h["position_mm"] < 2.0 and h["rotation_deg"] < 0.2 and h["rms_px"] < 0.5, h


def test_from_the_wrist_every_object_in_view_within_the_targets(report):
    for key in ("wrist_static", "wrist_moving"):
        for name, s in report[key].items():
            if s["position_mm"]["n"]:
                assert s["position_mm"]["median"] <= 5.0 and s["position_mm"]["max"] <= 15.0, (key, name, s)
                assert s["yaw_deg"]["max"] <= 3.0, (key, name, s)
    # from home or the overview the wrist sees every object but the drawer, whose tag (on the
    # cabinet top, by the tray) is behind the hand's field of view from both poses
    seen = {n for n, s in report["wrist_static"].items() if s["position_mm"]["n"]}
    assert seen >= {"button", "bowl", "plate", "shelf", "corn"}, report["wrist_static"]
    assert report["wrist_static"]["button"]["missed"] == 0 and report["wrist_static"]["corn"]["missed"] == 0


def test_hand_eye_refuses_joints_of_another_moment_and_too_few_views():
    """A view whose joints were read 0.03 rad (joint1) away from where the frame was taken — the
    arm moved while it was taken — is refused, as is a calibration from fewer views than asked."""
    import numpy as np

    from causeway_core.camera_calibration import CalibrationError, solve_camera_pose
    from causeway_core.kinematics import XArm6Kinematics
    from causeway_core.tags import detect_tags, load_tag_layout, transform
    from causeway_ros.calibrate_cli import sim_views

    layout, kin = load_tag_layout(), XArm6Kinematics()
    images, joints, K, _D, _size = sim_views(800)
    detections = [detect_tags(img) for img in images]
    flange = [transform(*kin.frame_pose(q, "link6")) for q in joints]
    fit = solve_camera_pose(detections, layout, K, parent_poses=flange, min_frames=3)
    assert fit.frames == 6 and fit.worst_frame_rms_px < 0.5
    late = [q.copy() for q in joints]
    late[2][0] += 0.03
    with pytest.raises(CalibrationError, match="arm moved while a frame was taken"):
        solve_camera_pose(detections, layout, K, min_frames=3,
                          parent_poses=[transform(*kin.frame_pose(q, "link6")) for q in late])
    with pytest.raises(CalibrationError, match="2 of 2 frames saw a reference tag; need 3"):
        solve_camera_pose(detections[:2], layout, K, parent_poses=flange[:2], min_frames=3, min_tags=1)
    with pytest.raises(CalibrationError, match="6 frames but 5 parent poses"):
        solve_camera_pose(detections, layout, K, parent_poses=flange[:5])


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
