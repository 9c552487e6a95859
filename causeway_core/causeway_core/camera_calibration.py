"""Camera calibration of the cell: intrinsics and each camera's pose (``camera_calibration.yaml``).

Format (``hardware_config/config/camera_calibration.yaml``; SI units, quaternions x, y, z, w)::

    cameras:
      front:
        parent: link_base              # the frame the pose is given in
        position: [1.3, 0.0, 1.0]      # m, the optical centre
        orientation: [x, y, z, w]      # optical frame: z forward, x right, y down (REP 103)
        width: 1280                    # px: the stream the intrinsics belong to
        height: 1280
        K: [fx, 0, cx, 0, fy, cy, 0, 0, 1]
        D: [k1, k2, p1, p2, k3]        # plumb_bob
        reprojection_rms_px: 0.21      # written by `causeway calibrate extrinsics`

The tag localizer takes the intrinsics from the camera's ``camera_info`` when it publishes one
and from this file otherwise; the pose always comes from this file, written by
:func:`solve_camera_pose` (``causeway calibrate extrinsics``) from the reference tags of
``tags.yaml``, whose poses in ``link_base`` are known.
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

PARENTS = ("link_base",)  # a wrist camera (parent link6, hand-eye) is not calibrated by this module yet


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

    def as_dict(self) -> dict:
        d = {"parent": self.parent,
             "position": [round(float(v), 6) for v in self.pose[:3, 3]],
             "orientation": [round(float(v), 8) for v in quat_from_rotation(self.pose[:3, :3])],
             "width": int(self.width), "height": int(self.height),
             "K": [round(float(v), 6) for v in self.K.reshape(9)],
             "D": [round(float(v), 8) for v in self.D]}
        if self.reprojection_rms_px is not None:
            d["reprojection_rms_px"] = round(float(self.reprojection_rms_px), 4)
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
                             c.get("reprojection_rms_px"))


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
# frame (z forward, x right, y down) in `parent`; written by `causeway calibrate extrinsics` from
# the reference tags of tags.yaml. Intrinsics: of the stream of width x height px.
"""


def write_camera_calibration(path: str | Path, cameras: Mapping[str, CameraCalibration], header: str = HEADER) -> None:
    """Write ``cameras`` (atomically: a crash leaves the old file)."""
    path = Path(path)
    body = yaml.safe_dump({"cameras": {n: c.as_dict() for n, c in cameras.items()}},
                          sort_keys=False, default_flow_style=None)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(header + body)
    tmp.replace(path)


@dataclass(frozen=True)
class CameraPoseFit:
    pose: np.ndarray  # (4, 4) optical frame in link_base
    rms_px: float  # reprojection error of the reference corners
    tags: tuple[int, ...]  # reference tags used


def solve_camera_pose(frames: Iterable[Iterable[Detection]], layout: TagLayout, K, D=None,
                      min_tags: int = 3, max_rms_px: float = 2.0) -> CameraPoseFit:
    """The camera's pose in link_base from detections of the reference tags in one or more frames
    of a still camera: PnP (iterative, from the IPPE solution of the largest tag) on every
    reference corner seen; refused with fewer than ``min_tags`` distinct tags or a reprojection
    error above ``max_rms_px`` (a moved tag, a wrong size, wrong intrinsics)."""
    import cv2

    refs = {m.id: m for m in layout.reference}
    world, image, used = [], [], set()
    for frame in frames:
        seen = [d for d in frame if d.id in refs]
        ids = [d.id for d in seen]
        for d in seen:
            if ids.count(d.id) > 1:
                continue  # one reference id twice in a frame: neither is trusted
            m = refs[d.id]
            world.append((m.pose[:3, :3] @ tag_corners(m.size).T).T + m.pose[:3, 3])
            image.append(d.corners)
            used.add(d.id)
    if len(used) < min_tags:
        raise CalibrationError(f"saw reference tags {sorted(used)}; need at least {min_tags} distinct ones of "
                               f"{sorted(refs)} (tags.yaml reference)")
    W, I = np.concatenate(world), np.concatenate(image)
    K = np.asarray(K, dtype=float).reshape(3, 3)
    D = None if D is None else np.asarray(D, dtype=float)
    ok, rvec, tvec = cv2.solvePnP(W, I, K, D, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise CalibrationError("PnP on the reference corners failed")
    rvec, tvec = cv2.solvePnPRefineLM(W, I, K, D, rvec, tvec)
    proj, _ = cv2.projectPoints(W, rvec, tvec, K, D)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - I) ** 2, axis=1))))
    if rms > max_rms_px:
        raise CalibrationError(f"reprojection error {rms:.2f} px > {max_rms_px} px: a reference tag moved, its "
                               "size or pose in tags.yaml is wrong, or the intrinsics do not fit this stream")
    T_cam_base = transform(tvec.ravel(), cv2.Rodrigues(rvec)[0])
    return CameraPoseFit(np.linalg.inv(T_cam_base), rms, tuple(sorted(used)))
