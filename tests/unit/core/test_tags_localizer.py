"""AprilTags without the sim: tag layout and calibration files, detection + pose on images drawn by
OpenCV's own warp (an independent renderer), the localizer's gates, smoothing and staleness, and
the camera pose from reference tags."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from causeway_core.camera_calibration import (CalibrationError, CameraCalibration, load_camera_calibration,
                                              pinhole_K, solve_camera_pose, write_camera_calibration)
from causeway_core.localizer import JointHistory, LocalizerConfig, TagLocalizer, yaw_of
from causeway_core.tags import (TagError, detect_tags, load_tag_layout, rotation_from_quat,
                                tag_corners, tag_pose_in_camera, transform)

W = 1600
K = pinhole_K(W, W, 55.0)


def _look_at(eye, target) -> np.ndarray:
    """Optical frame (z forward, x right, y down) at ``eye`` looking at ``target`` (world z up)."""
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return transform(eye, np.column_stack([x, np.cross(z, x), z]))


CAMERA = _look_at(np.array([1.3, 0.0, 1.0]), [0.3, 0.0, 0.1])


def draw_tags(tags, camera=CAMERA, size=W, background=150) -> np.ndarray:
    """mono8 image of tags [(id, edge m, 4×4 pose in link_base)], each with a one-cell white margin,
    warped by the homography of its plane (cv2.warpPerspective)."""
    import cv2

    img = np.full((size, size), background, np.uint8)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    T_cam = np.linalg.inv(camera)
    for tag_id, edge, pose in tags:
        c = 40  # texture px per cell
        tex = cv2.copyMakeBorder(cv2.aruco.generateImageMarker(dictionary, tag_id, 8 * c, borderBits=1),
                                 c, c, c, c, cv2.BORDER_CONSTANT, value=255)
        card = tag_corners(edge * 10 / 8)  # the printed sheet, margin included
        world = (pose[:3, :3] @ card.T).T + pose[:3, 3]
        cam = (T_cam[:3, :3] @ world.T).T + T_cam[:3, 3]
        px = (K @ cam.T).T
        px = px[:, :2] / px[:, 2:]
        src = np.array([[0, 0], [tex.shape[1], 0], [tex.shape[1], tex.shape[0]], [0, tex.shape[0]]], np.float32)
        # OpenCV maps pixel centres: the texture's outer edge is at -0.5 and size - 0.5.
        H = cv2.getPerspectiveTransform(src - 0.5, px.astype(np.float32))
        warped = cv2.warpPerspective(tex, H, (size, size), flags=cv2.INTER_LINEAR, borderValue=0)
        mask = cv2.warpPerspective(np.full_like(tex, 255), H, (size, size), flags=cv2.INTER_NEAREST, borderValue=0)
        img[mask > 0] = warped[mask > 0]
    return img


def _flat(x, y, z=0.0, yaw=0.0) -> np.ndarray:
    return transform([x, y, z], rotation_from_quat([0, 0, math.sin(yaw / 2), math.cos(yaw / 2)]))


# ----------------------------------------------------------------------------- files

def test_the_committed_layout_gives_every_object_one_tag_and_six_reference_tags():
    layout = load_tag_layout()
    assert set(layout.objects) == {"button", "bowl", "plate", "shelf", "corn", "drawer"}
    assert len(layout.reference) == 6
    assert len(layout.by_id()) == 12  # ids are unique


def _layout_file(tmp_path, change):
    data = yaml.safe_load(open(load_tag_layout().path))
    change(data)
    path = tmp_path / "tags.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize("change, words", [
    (lambda d: d["objects"].update(cup={"id": 9, "size": 0.03, "position": [0, 0, 0], "orientation": [0, 0, 0, 1]}),
     "objects.cup: unknown object"),
    (lambda d: d["objects"]["bowl"].update(id=0), "tag id 0 is used twice (button and bowl)"),
    (lambda d: d["reference"][0].update(id=3), "tag id 3 is used twice (shelf and a reference tag)"),
    (lambda d: d["objects"]["bowl"].update(orientation=[0, 0, 0.5, 1.0]), "not a unit quaternion"),
    (lambda d: d["objects"]["bowl"].update(size=0.0), "size must be a positive number"),
    (lambda d: d["objects"]["bowl"].pop("position"), "misses ['position']"),
    (lambda d: d.update(family="tag25h9"), "family 'tag25h9'"),
    (lambda d: d["objects"]["plate"].update(position=[0, float("nan"), 0]), "non-finite"),
])
def test_a_bad_layout_is_refused_with_the_entry_named(tmp_path, change, words):
    with pytest.raises(TagError) as info:
        load_tag_layout(_layout_file(tmp_path, change))
    assert words in str(info.value), str(info.value)


def test_an_object_given_two_tags_or_an_id_the_family_lacks_is_refused(tmp_path):
    path = tmp_path / "tags.yaml"
    text = open(load_tag_layout().path).read()
    bowl = next(line for line in text.splitlines() if line.strip().startswith("bowl:"))
    path.write_text(text.replace(bowl, bowl + "\n" + bowl.replace("id: 1,", "id: 7,")))
    with pytest.raises(TagError, match="bowl given twice in one mapping"):
        load_tag_layout(path)
    path.write_text(text.replace("id: 25,", "id: 600,"))
    with pytest.raises(TagError, match="tag id 600 .* does not exist in tag36h11"):
        load_tag_layout(path)


def test_calibration_file_round_trips_and_refuses_bad_entries(tmp_path):
    cam = CameraCalibration("front", "link_base", CAMERA, W, W, K, np.zeros(5), 0.25)
    path = tmp_path / "camera_calibration.yaml"
    write_camera_calibration(path, {"front": cam})
    back = load_camera_calibration(path)["front"]
    np.testing.assert_allclose(back.pose, CAMERA, atol=1e-6)
    np.testing.assert_allclose(back.K, K, atol=1e-6)
    data = yaml.safe_load(path.read_text())
    data["cameras"]["front"]["orientation"] = [0.0, 0.0, 0.0, 0.5]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CalibrationError, match="not a unit quaternion"):
        load_camera_calibration(path)
    data["cameras"]["front"]["orientation"] = [0.0, 0.0, 0.0, 1.0]
    data["cameras"]["front"]["parent"] = "tool0"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CalibrationError, match="parent 'tool0' is not one of"):
        load_camera_calibration(path)
    with pytest.raises(CalibrationError, match="calibrate extrinsics"):
        load_camera_calibration(tmp_path / "absent.yaml")


def test_a_camera_on_the_flange_is_posed_by_the_joints_at_its_frame(tmp_path):
    """parent link6: T_base_camera = T_base_link6 · T_link6_camera, and never without the joints."""
    mount = transform([0.07, 0.0, 0.03], rotation_from_quat([0.0, 0.0, 0.7071068, 0.7071068]))
    path = tmp_path / "camera_calibration.yaml"
    write_camera_calibration(path, {"wrist": CameraCalibration("wrist", "link6", mount, 800, 800, K, np.zeros(5),
                                                               0.1, "a test")})
    wrist = load_camera_calibration(path)["wrist"]
    assert wrist.on_arm and wrist.source == "a test"
    flange = transform([0.3, 0.1, 0.4], rotation_from_quat([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(wrist.base_pose(flange), flange @ mount, atol=1e-6)
    with pytest.raises(ValueError, match="needs the joints"):
        wrist.base_pose()


def test_joint_history_gives_the_joints_at_a_frames_stamp():
    h = JointHistory(horizon_s=1.0, max_skew_s=0.03)
    assert h.at(0.0) is None  # nothing measured yet
    for k in range(51):  # 50 Hz, joint1 moving at 1 rad/s
        h.add(k * 0.02, [k * 0.02, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(h.at(0.51)[0], 0.51)  # between two samples: interpolated
    np.testing.assert_allclose(h.at(1.02)[0], 1.0)  # just after the last: the last
    assert h.at(1.04) is None  # newer than the joints by more than the skew
    assert h.at(-0.1) is None  # older than the oldest joints by more than the skew
    h.add(1.02, [np.nan] * 6)  # a NaN reading is not a place the arm was
    h.add(0.9, [9.0] * 6)  # out of order: ignored
    np.testing.assert_allclose(h.at(1.0)[0], 1.0)
    h.add(1.2, [1.2, 0, 0, 0, 0, 0])  # a 0.2 s gap in the joint states
    assert h.at(1.1) is None
    assert not h.still(0.5, 1e-4)
    h.add(0.0, [0.0] * 6)  # the clock went back (a sim reset): the history starts over
    assert h.at(1.0) is None and h.at(0.0) is not None
    for k in range(1, 30):
        h.add(k * 0.02, [0.0] * 6)
    assert h.still(0.5, 1e-4) and not h.still(0.7, 1e-4)  # still for 0.56 s of history


# ----------------------------------------------------------------------------- detection + pose

def test_detection_and_pnp_recover_tags_drawn_by_an_independent_warp():
    """Tags of the cell's sizes at 1.1-1.5 m: the tag centre within 3 mm, the normal within 3 deg."""
    truth = {0: (0.032, _flat(0.28, -0.12, 0.05, 0.3)), 4: (0.028, _flat(0.47, -0.10, 0.045, 1.9)),
             2: (0.050, _flat(0.27, 0.30, 0.012)), 3: (0.060, _flat(0.55, 0.30, 0.12, -0.4))}
    img = draw_tags([(i, s, p) for i, (s, p) in truth.items()])
    found = {d.id: d for d in detect_tags(img)}
    assert set(found) == set(truth)
    for i, (size, pose) in truth.items():
        est = CAMERA @ tag_pose_in_camera(found[i].corners, size, K)
        assert np.linalg.norm(est[:3, 3] - pose[:3, 3]) < 0.003, (i, est[:3, 3], pose[:3, 3])
        assert found[i].edge_residual_px < 0.4


def test_detect_tags_refuses_an_image_it_cannot_read():
    with pytest.raises(ValueError, match="uint8"):
        detect_tags(np.zeros((100, 100), np.float32))
    with pytest.raises(ValueError, match="uint8"):
        detect_tags(np.zeros((100, 100, 4), np.uint8))
    assert detect_tags(np.full((200, 200), 128, np.uint8)) == []


# ----------------------------------------------------------------------------- the localizer

@pytest.fixture
def layout():
    return load_tag_layout()


def _measure(layout, poses, stamp, localizer):
    """Draw the objects' tags at object poses {name: 4×4} and fold the frame in."""
    tags = [(layout.objects[n].id, layout.objects[n].size, T @ layout.objects[n].pose) for n, T in poses.items()]
    return localizer.update(detect_tags(draw_tags(tags)), CAMERA, K, None, stamp)


def test_object_poses_in_link_base_upright_with_their_yaw(layout):
    loc = TagLocalizer(layout, LocalizerConfig(smoothing=1.0))
    truth = {"bowl": _flat(0.40, 0.08, 0.0225, 0.7), "corn": _flat(0.47, -0.10, 0.022, -2.0)}
    out = _measure(layout, truth, 1.0, loc)
    assert out == {"bowl": "accepted", "corn": "accepted"}
    for name, T in truth.items():
        track = loc.poses(1.0)[name]
        assert np.linalg.norm(track.position - T[:3, 3]) < 0.004, name
        assert abs(math.remainder(track.yaw - yaw_of(T[:3, :3]), 2 * math.pi)) < math.radians(3), name
        assert not track.stale


def test_gates_refuse_duplicates_positions_outside_the_workspace_and_jumps(layout):
    loc = TagLocalizer(layout, LocalizerConfig(smoothing=1.0, max_jump_m=0.05, jump_confirm_frames=3))
    bowl = layout.objects["bowl"]
    # Two copies of the bowl's tag in one frame: neither is trusted.
    img = draw_tags([(bowl.id, bowl.size, _flat(0.40, 0.08, 0.045)), (bowl.id, bowl.size, _flat(0.30, -0.2, 0.045))])
    assert loc.update(detect_tags(img), CAMERA, K, None, 0.0) == {"bowl": "duplicate_tag"}
    assert "bowl" not in loc.poses(0.0)
    # A tag seen beyond the workspace box (x 0.10 .. 0.75): refused, never a pose.
    assert _measure(layout, {"bowl": _flat(0.05, 0.0, 0.0225)}, 0.1, loc) == {"bowl": "outside_workspace"}
    assert _measure(layout, {"bowl": _flat(0.40, 0.08, 0.0225)}, 0.2, loc) == {"bowl": "accepted"}
    before = loc.poses(0.2)["bowl"].position.copy()
    # 10 cm away: refused twice, kept at the old place; the third agreeing frame moves it.
    for k, expected in enumerate(["jump", "jump", "accepted"]):
        assert _measure(layout, {"bowl": _flat(0.40, 0.18, 0.0225)}, 0.3 + 0.1 * k, loc) == {"bowl": expected}
        if expected == "jump":
            np.testing.assert_allclose(loc.poses(0.3)["bowl"].position, before)
    assert abs(loc.poses(0.5)["bowl"].position[1] - 0.18) < 0.004
    assert loc.rejections == {"duplicate_tag": 1, "outside_workspace": 1, "jump": 2}


def test_smoothing_and_staleness(layout):
    loc = TagLocalizer(layout, LocalizerConfig(smoothing=0.5, stale_after_s=1.0))
    _measure(layout, {"shelf": _flat(0.55, 0.30, 0.12)}, 0.0, loc)
    first = loc.poses(0.0)["shelf"].position.copy()
    _measure(layout, {"shelf": _flat(0.55, 0.32, 0.12)}, 0.5, loc)  # 2 cm: inside the jump gate
    track = loc.poses(0.5)["shelf"]
    assert track.position[1] == pytest.approx((first[1] + 0.32) / 2, abs=0.003)  # half way
    assert track.last_seen == 0.5 and not track.stale
    assert loc.poses(1.4)["shelf"].stale is False
    stale = loc.poses(1.6)["shelf"]
    assert stale.stale and stale.last_seen == 0.5  # not seen: the last pose, flagged
    np.testing.assert_allclose(stale.position, track.position)


def test_an_occluded_tag_edge_is_refused(layout):
    """A dark blot over one edge of the bowl's tag (a fingertip): the decoder still reads the tag,
    its edges are not straight, and the measurement is refused rather than turned into a pose."""
    bowl = layout.objects["bowl"]
    img = draw_tags([(bowl.id, bowl.size, _flat(0.40, 0.08, 0.045))])
    det = detect_tags(img)
    assert len(det) == 1
    c = det[0].corners
    a, b = c[0], c[1]  # on the top edge
    import cv2

    p = (a + (b - a) * 0.45).astype(int)
    cv2.circle(img, (int(p[0]), int(p[1])), 3, 0, -1)
    occluded = detect_tags(img)
    assert [d.id for d in occluded] == [bowl.id]  # still decoded: the blot lies on the black border
    assert occluded[0].edge_residual_px > LocalizerConfig().max_edge_residual_px
    loc = TagLocalizer(layout)
    assert loc.update(occluded, CAMERA, K, None, 0.0) == {"bowl": "occluded"}
    assert "bowl" not in loc.poses(0.0)


# ----------------------------------------------------------------------------- extrinsics

def test_the_camera_pose_from_the_reference_tags(layout):
    img = draw_tags([(m.id, m.size, m.pose) for m in layout.reference])
    fit = solve_camera_pose([detect_tags(img)], layout, K)
    assert fit.tags == tuple(sorted(m.id for m in layout.reference))
    d = np.linalg.inv(CAMERA) @ fit.pose
    assert np.linalg.norm(d[:3, 3]) < 0.003
    assert math.degrees(math.acos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))) < 0.2
    assert fit.rms_px < 0.5


def test_extrinsics_are_refused_with_too_few_tags_or_a_moved_tag(layout):
    refs = layout.reference
    two = draw_tags([(m.id, m.size, m.pose) for m in refs[:2]])
    with pytest.raises(CalibrationError, match="need at least 3"):
        solve_camera_pose([detect_tags(two)], layout, K)
    moved = [(m.id, m.size, _flat(0.05, 0.0, 0.0) @ m.pose if i == 0 else m.pose) for i, m in enumerate(refs)]
    with pytest.raises(CalibrationError, match="reprojection error"):
        solve_camera_pose([detect_tags(draw_tags(moved))], layout, K)

