"""Camera calibration of the cell: intrinsics and each camera's pose (``camera_calibration.yaml``).

Format (``hardware_config/config/camera_calibration.yaml``; SI units, quaternions x, y, z, w)::

    cameras:
      front:
        parent: link_base              # the frame the pose is given in: link_base or link6
        position: [1.3, 0.0, 1.0]      # m, the optical centre
        orientation: [x, y, z, w]      # optical frame: z forward, x right, y down (REP 103)
        width: 1280                    # px: the stream the intrinsics belong to
        height: 1280
        K: [fx, 0, cx, 0, fy, cy, 0, 0, 1]
        D: [k1, k2, p1, p2, k3]        # plumb_bob
        reprojection_rms_px: 0.21      # written by `causeway calibrate extrinsics`
        source: "..."                  # what it was calibrated from, and when (written with it)

The tag localizer takes the intrinsics from the camera's ``camera_info`` when it publishes one
and from this file otherwise; the pose always comes from this file, written by
:func:`solve_camera_pose` from the reference tags of ``tags.yaml``, whose poses in ``link_base``
are known: ``causeway calibrate extrinsics`` for a camera fixed in the cell (parent
``link_base``), ``causeway calibrate hand-eye`` for the wrist camera (parent ``link6``, the
flange: the camera moves with it). A wrist camera's pose in ``link_base`` at a frame is
T_base_camera = FK_link6(q) · T_link6_camera, with q the joints measured at the frame's stamp
(:meth:`CameraCalibration.base_pose`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from causeway_core.scene import number_list, read_yaml, unit_quaternion
from causeway_core.tags import (Detection, TagLayout, quat_from_rotation, rotation_from_quat, tag_corners,
                                transform)

__all__ = ["CalibrationError", "CameraCalibration", "CameraPoseFit", "load_camera_calibration", "pinhole_K",
           "solve_camera_pose", "write_camera_calibration"]

FIXED_PARENT = "link_base"  # a camera fixed in the cell
FLANGE_PARENT = "link6"  # a camera on the arm's flange (hand-eye calibrated; its frame from FK)
PARENTS = (FIXED_PARENT, FLANGE_PARENT)


def pinhole_K(width: int, height: int, fovy_deg: float) -> np.ndarray:
    """3×3 intrinsics of an ideal pinhole (a MuJoCo camera): square pixels, vertical field of view
    ``fovy_deg``, the optical axis through the image centre — (W − 1)/2, (H − 1)/2 with pixel
    centres at integers (OpenCV's and ``camera_info``'s convention)."""
    f = 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
    return np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


class CalibrationError(ValueError):
    """A calibration file or fit that must not be used; the message says why."""


@dataclass(frozen=True)
class CameraCalibration:
    name: str
    parent: str
    pose: np.ndarray  # (4, 4) optical frame in ``parent``
    width: int
    height: int
    K: np.ndarray  # (3, 3)
    D: np.ndarray  # (5,)
    reprojection_rms_px: float | None = None
    source: str | None = None  # what the calibration was made from, and when

    @property
    def on_arm(self) -> bool:
        """True for a camera that moves with the flange (its pose in link_base needs the joints)."""
        return self.parent == FLANGE_PARENT

    def base_pose(self, T_base_flange: np.ndarray | None = None) -> np.ndarray:
        """4×4 optical frame in link_base: the pose itself for a fixed camera; for one on the arm,
        FK_link6(q) · pose with ``T_base_flange`` = FK_link6(q) at the frame's stamp."""
        if not self.on_arm:
            return self.pose
        if T_base_flange is None:
            raise ValueError(f"camera {self.name!r} is on {self.parent}: its pose needs the joints at the frame")
        return np.asarray(T_base_flange, dtype=float) @ self.pose

    def as_dict(self) -> dict:
        d = {"parent": self.parent,
             "position": [round(float(v), 6) for v in self.pose[:3, 3]],
             "orientation": [round(float(v), 8) for v in quat_from_rotation(self.pose[:3, :3])],
             "width": int(self.width), "height": int(self.height),
             "K": [round(float(v), 6) for v in self.K.reshape(9)],
             "D": [round(float(v), 8) for v in self.D]}
        if self.reprojection_rms_px is not None:
            d["reprojection_rms_px"] = round(float(self.reprojection_rms_px), 4)
        if self.source is not None:
            d["source"] = str(self.source)
        return d


def _numbers(value, n: int, where: str) -> np.ndarray:
    return number_list(value, n, where, CalibrationError)


def _camera(name: str, c, where: str) -> CameraCalibration:
    keys = {"parent", "position", "orientation", "width", "height", "K", "D"}
    if not isinstance(c, Mapping) or keys - set(c):
        raise CalibrationError(f"{where}: camera {name!r} needs {sorted(keys)}")
    if c["parent"] not in PARENTS:
        raise CalibrationError(f"{where}: camera {name!r}: parent {c['parent']!r} is not one of {list(PARENTS)}")
    q = unit_quaternion(c["orientation"], f"{where}: {name}.orientation", CalibrationError)
    width, height = c["width"], c["height"]
    if any(isinstance(v, bool) or not isinstance(v, int) or v <= 0 for v in (width, height)):
        raise CalibrationError(f"{where}: {name}: width and height must be positive integers (px)")
    K = _numbers(c["K"], 9, f"{where}: {name}.K").reshape(3, 3)
    if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0 or K[1, 0] or K[2, 0] or K[2, 1]:
        raise CalibrationError(f"{where}: {name}.K is not a pinhole camera matrix: {K.reshape(9).tolist()}")
    return CameraCalibration(name, str(c["parent"]),
                             transform(_numbers(c["position"], 3, f"{where}: {name}.position"),
                                       rotation_from_quat(q)),
                             int(width), int(height), K, _numbers(c["D"], 5, f"{where}: {name}.D"),
                             c.get("reprojection_rms_px"), None if c.get("source") is None else str(c["source"]))


def load_camera_calibration(path: str | Path | None = None) -> dict[str, CameraCalibration]:
    """The calibrated cameras at ``path`` (default ``hardware_config/config/camera_calibration.yaml``)."""
    if path is None:
        from causeway_core.paths import config_file

        path = config_file("camera_calibration.yaml")
    path = Path(path)
    data = read_yaml(path, f"no camera calibration {path}: run `causeway calibrate extrinsics`", CalibrationError)
    if not isinstance(data, Mapping) or not isinstance(data.get("cameras"), Mapping):
        raise CalibrationError(f"{path}: a camera calibration is a mapping with cameras: {{name: camera}}")
    return {str(n): _camera(str(n), c, str(path)) for n, c in data["cameras"].items()}


HEADER = """\
# Calibrated cameras of the cell (causeway_core/camera_calibration.py: format). Pose: the optical
# frame (z forward, x right, y down) in `parent`; written from the reference tags of tags.yaml by
# `causeway calibrate extrinsics` (parent link_base: a fixed camera) or `causeway calibrate
# hand-eye` (parent link6: a camera on the flange). Intrinsics: of the stream of width x height px.
"""


def write_camera_calibration(path: str | Path, cameras: Mapping[str, CameraCalibration], header: str = HEADER) -> None:
    """Write ``cameras`` (atomically: a crash leaves the old file)."""
    path = Path(path)
    body = yaml.safe_dump({"cameras": {n: c.as_dict() for n, c in cameras.items()}},
                          sort_keys=False, default_flow_style=None, width=1000)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(header + body)
    tmp.replace(path)


@dataclass(frozen=True)
class CameraPoseFit:
    pose: np.ndarray  # (4, 4) optical frame in the parent frame (link_base, or link6 for hand-eye)
    rms_px: float  # reprojection error of the reference corners, all frames
    tags: tuple[int, ...]  # reference tags used
    frames: int = 1  # frames that saw a reference tag
    worst_frame_rms_px: float = 0.0  # the largest per-frame reprojection error


def solve_camera_pose(frames: Iterable[Iterable[Detection]], layout: TagLayout, K, D=None,
                      min_tags: int = 3, max_rms_px: float = 2.0,
                      parent_poses: Iterable[np.ndarray] | None = None, min_frames: int = 1) -> CameraPoseFit:
    """The camera's pose in its parent frame from detections of the reference tags, refused with
    fewer than ``min_tags`` distinct tags or ``min_frames`` frames that saw one, or a reprojection
    error above ``max_rms_px`` over all corners or in any one frame (a moved tag, a wrong size,
    wrong intrinsics; for hand-eye also joints not measured when the frame was taken).

    ``parent_poses`` None: a still camera fixed in link_base (``causeway calibrate extrinsics``).
    Else one T_base_parent per frame (FK_link6(q) at the frame, ``causeway calibrate hand-eye``):
    the camera is fixed in the parent, so every reference corner p is moved into the parent frame
    of its frame, T_base_parent⁻¹ p, and one PnP over the corners of all frames gives
    T_parent_camera — the eye-in-hand problem solved directly against tags of known pose, not as
    AX = XB (the table's tags are taught in link_base, so each view fixes the camera on its own)."""
    import cv2

    refs = {m.id: m for m in layout.reference}
    frames = [list(f) for f in frames]
    parents = [np.eye(4)] * len(frames) if parent_poses is None else [np.asarray(T, float) for T in parent_poses]
    if len(parents) != len(frames):
        raise CalibrationError(f"{len(frames)} frames but {len(parents)} parent poses")
    world, image, used, owner = [], [], set(), []
    for i, (frame, T_base_parent) in enumerate(zip(frames, parents)):
        T_parent_base = np.linalg.inv(T_base_parent)
        ids = [d.id for d in frame if d.id in refs]
        for d in frame:
            if d.id not in refs or ids.count(d.id) > 1:
                continue  # not a reference tag, or one reference id twice in a frame: neither is trusted
            m = refs[d.id]
            corners = (m.pose[:3, :3] @ tag_corners(m.size).T).T + m.pose[:3, 3]
            world.append((T_parent_base[:3, :3] @ corners.T).T + T_parent_base[:3, 3])
            image.append(d.corners)
            owner += [i] * 4
            used.add(d.id)
    seen_frames = len(set(owner))
    if len(used) < min_tags:
        raise CalibrationError(f"saw reference tags {sorted(used)}; need at least {min_tags} distinct ones of "
                               f"{sorted(refs)} (tags.yaml reference)")
    if seen_frames < min_frames:
        raise CalibrationError(f"{seen_frames} of {len(frames)} frames saw a reference tag; need {min_frames}")
    W, I = np.concatenate(world), np.concatenate(image)
    K = np.asarray(K, dtype=float).reshape(3, 3)
    D = None if D is None else np.asarray(D, dtype=float)
    ok, rvec, tvec = cv2.solvePnP(W, I, K, D, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise CalibrationError("PnP on the reference corners failed")
    rvec, tvec = cv2.solvePnPRefineLM(W, I, K, D, rvec, tvec)
    proj, _ = cv2.projectPoints(W, rvec, tvec, K, D)
    err2 = np.sum((proj.reshape(-1, 2) - I) ** 2, axis=1)
    rms = float(np.sqrt(np.mean(err2)))
    owner = np.asarray(owner)
    worst = max(float(np.sqrt(np.mean(err2[owner == i]))) for i in set(owner.tolist()))
    if rms > max_rms_px or worst > 2 * max_rms_px:
        raise CalibrationError(f"reprojection error {rms:.2f} px (worst frame {worst:.2f} px) > {max_rms_px} px "
                               f"(a frame: {2 * max_rms_px} px): a reference tag moved, its size or pose in tags.yaml "
                               "is wrong, the intrinsics do not fit this stream"
                               + ("" if parent_poses is None else ", or the arm moved while a frame was taken"))
    T_cam_parent = transform(tvec.ravel(), cv2.Rodrigues(rvec)[0])
    return CameraPoseFit(np.linalg.inv(T_cam_parent), rms, tuple(sorted(used)), seen_frames, worst)
