"""AprilTag fiducials of the cell: the layout file, detection, and a tag's pose in a camera.

The layout (``hardware_config/config/tags.yaml``) gives, per object of the task library, one tag
(id, edge of its black square ``size`` [m], and the tag's frame in the object's frame), and the
reference tags fixed to the table with their poses in ``link_base`` (camera calibration). A file is
refused, with the entry named, when it names an unknown object or family, uses one id twice or an id
the family lacks, gives one object two tags (a key twice), has a non-positive size, a non-unit
quaternion or a non-finite number.

Detection is OpenCV's AprilTag 36h11 decoder (``cv2.aruco``), corners refined on the
square's edges (:func:`refine_corners`); a tag's
pose in the camera is the IPPE-square solution of its four corners (``cv2.solvePnP``), in the
camera's *optical* frame (z forward, x right, y down; REP 103/ROS ``camera_info`` convention).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from causeway_core.scene import library_objects, number_list, read_yaml, unit_quaternion

__all__ = ["Detection", "TagError", "TagLayout", "TagMount", "detect_tags", "load_tag_layout",
           "rotation_from_quat", "quat_from_rotation", "tag_corners", "tag_pose_candidates", "tag_pose_in_camera",
           "transform"]

#: families this module decodes, and how many ids each has.
FAMILIES = {"tag36h11": 587}


class TagError(ValueError):
    """A tag layout that must not be used; the message names the file and entry."""


def rotation_from_quat(q) -> np.ndarray:
    """3×3 rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quat_from_rotation(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w, w ≥ 0) of a 3×3 rotation."""
    m = np.asarray(R, dtype=float)
    tr = float(np.trace(m))
    if tr > 0:  # Shepperd's method: divide by the largest of w, x, y, z
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 1e-12))
        q = np.zeros(4)
        q[i], q[j], q[k] = s / 4, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def transform(position, R) -> np.ndarray:
    """4×4 homogeneous transform of a position [m] and rotation."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=float)
    T[:3, 3] = np.asarray(position, dtype=float)
    return T


def tag_corners(size: float) -> np.ndarray:
    """(4, 3) corners of a tag's black square in its own frame, in the detector's order
    (top-left, top-right, bottom-right, bottom-left of the printed image)."""
    s = size / 2
    return np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])


@dataclass(frozen=True)
class TagMount:
    """One tag: its id, edge ``size`` [m] and its frame ``pose`` (4×4) in the frame it is fixed to
    (the object's frame for an object tag, ``link_base`` for a reference tag)."""

    id: int
    size: float
    pose: np.ndarray
    object: str | None = None  # None: a reference tag


@dataclass(frozen=True)
class TagLayout:
    family: str
    objects: dict[str, TagMount]  # object name -> its tag
    reference: tuple[TagMount, ...]  # poses in link_base
    path: Path | None = None

    def by_id(self) -> dict[int, TagMount]:
        return {m.id: m for m in (*self.objects.values(), *self.reference)}


def _mount(entry, where: str, obj: str | None) -> TagMount:
    if not isinstance(entry, Mapping):
        raise TagError(f"{where} must be a mapping with id, size, position, orientation, got {entry!r}")
    keys = {"id", "size", "position", "orientation"}
    missing, extra = sorted(keys - set(entry)), sorted(set(entry) - keys)
    if missing or extra:
        raise TagError(f"{where}: " + "; ".join(
            ([f"misses {missing}"] if missing else []) + ([f"unknown fields {extra}"] if extra else [])))
    tag_id, size = entry["id"], entry["size"]
    if isinstance(tag_id, bool) or not isinstance(tag_id, int) or tag_id < 0:
        raise TagError(f"{where}: id must be an integer >= 0, got {tag_id!r}")
    if isinstance(size, bool) or not isinstance(size, (int, float)) or not np.isfinite(size) or size <= 0:
        raise TagError(f"{where}: size must be a positive number of metres, got {size!r}")
    p = number_list(entry["position"], 3, f"{where}.position", TagError)
    q = unit_quaternion(entry["orientation"], f"{where}.orientation", TagError)
    return TagMount(int(tag_id), float(size), transform(p, rotation_from_quat(q)), obj)


def load_tag_layout(path: str | Path | None = None, library=None) -> TagLayout:
    """The tag layout at ``path`` (default ``hardware_config/config/tags.yaml``), checked."""
    if path is None:
        from causeway_core.paths import config_file

        path = config_file("tags.yaml")
    path = Path(path)
    data = read_yaml(path, f"no tag layout {path}", TagError)
    if not isinstance(data, Mapping) or set(data) - {"family", "objects", "reference"} or "objects" not in data:
        raise TagError(f"{path}: a tag layout is a mapping with family, objects and (optional) reference")
    family = data.get("family", "tag36h11")
    if family not in FAMILIES:
        raise TagError(f"{path}: family {family!r} is not one of {list(FAMILIES)}")
    n_ids = FAMILIES[family]
    known = library_objects(library)
    if not isinstance(data["objects"], Mapping) or not data["objects"]:
        raise TagError(f"{path}: objects must map object names to their tags")
    objects: dict[str, TagMount] = {}
    for name, entry in data["objects"].items():
        if name not in known:
            raise TagError(f"{path}: objects.{name}: unknown object; the task library's objects are {list(known)}")
        objects[str(name)] = _mount(entry, f"{path}: objects.{name}", str(name))
    ref_entries = data.get("reference") or []
    if not isinstance(ref_entries, list):
        raise TagError(f"{path}: reference must be a list of tags")
    reference = tuple(_mount(e, f"{path}: reference[{i}]", None) for i, e in enumerate(ref_entries))
    seen: dict[int, str] = {}
    for m in (*objects.values(), *reference):
        owner = m.object or "a reference tag"
        if m.id >= n_ids:
            raise TagError(f"{path}: tag id {m.id} ({owner}) does not exist in {family} (ids 0..{n_ids - 1})")
        if m.id in seen:
            raise TagError(f"{path}: tag id {m.id} is used twice ({seen[m.id]} and {owner}): "
                           "two tags would claim one pose")
        seen[m.id] = owner
    return TagLayout(family, objects, reference, path)


@dataclass(frozen=True)
class Detection:
    id: int
    corners: np.ndarray  # (4, 2) px, detector order (see tag_corners)
    edge_residual_px: float = 0.0  # refine_corners: how far the square's edges are from straight lines


def _bilinear(gray: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Intensity of ``gray`` at sub-pixel points (N, 2) [x, y] (pixel centres at integers)."""
    h, w = gray.shape
    x = np.clip(pts[:, 0], 0, w - 1.001)
    y = np.clip(pts[:, 1], 0, h - 1.001)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    g = gray
    return ((1 - fx) * (1 - fy) * g[y0, x0] + fx * (1 - fy) * g[y0, x0 + 1]
            + (1 - fx) * fy * g[y0 + 1, x0] + fx * fy * g[y0 + 1, x0 + 1])


def refine_corners(gray: np.ndarray, corners: np.ndarray, search_px: float = 2.5,
                   samples: int = 16) -> tuple[np.ndarray, float]:
    """Corners as the intersections of the four edges of the black square, each edge a line fitted
    to the sub-pixel maxima of the dark-to-bright gradient across it (as AprilTag's own edge
    refinement). Sub-pixel corner search alone settles inside small tags (the tag's first data
    cells fall in its window): 12 mm median error at 1.4 m for 3 cm tags, against 1 mm from edges.

    Returns (corners, edge residual): the largest RMS distance [px] of an edge's points from its
    line — small for a clean edge, large where something crosses it (a finger over the tag); inf
    when the edges could not be fitted (the detector's corners are returned)."""
    g = np.asarray(gray, dtype=np.float64)
    c = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    centre = c.mean(axis=0)
    offsets = np.arange(-search_px, search_px + 1e-9, 0.25)
    lines, residual = [], 0.0
    for e in range(4):
        a, b = c[e], c[(e + 1) % 4]
        d = b - a
        t = d / np.linalg.norm(d)
        n = np.array([-t[1], t[0]])
        if np.dot(n, (a + b) / 2 - centre) < 0:
            n = -n  # outward: from the black square to its white margin
        pts = []
        for s in np.linspace(0.15, 0.85, samples):
            p0 = a + s * d
            prof = _bilinear(g, p0 + offsets[:, None] * n)
            der = np.gradient(prof)
            k = int(np.argmax(der))
            if der[k] <= 0 or k in (0, len(der) - 1):
                continue
            y0, y1, y2 = der[k - 1], der[k], der[k + 1]
            denom = y0 - 2 * y1 + y2
            shift = 0.5 * (y0 - y2) / denom if denom < 0 else 0.0
            pts.append(p0 + (offsets[k] + shift * 0.25) * n)
        if len(pts) < samples // 2:
            return c, float("inf")  # too few edge points: keep the detector's corners
        pts = np.asarray(pts)
        mean = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - mean)
        residual = max(residual, float(np.sqrt(np.mean(((pts - mean) @ vt[1]) ** 2))))
        lines.append((mean, vt[0]))
    out = np.empty_like(c)
    for i in range(4):  # corner i joins edge i-1 (ending at it) and edge i (starting at it)
        (p1, d1), (p2, d2) = lines[i - 1], lines[i]
        A = np.column_stack([d1, -d2])
        if abs(np.linalg.det(A)) < 1e-9:
            return c, float("inf")
        s1, _ = np.linalg.solve(A, p2 - p1)
        out[i] = p1 + s1 * d1
    if np.max(np.linalg.norm(out - c, axis=1)) > 2 * search_px:
        return c, float("inf")  # the fit went astray: keep the detector's corners
    return out, residual


def _detector(family: str):
    import cv2

    if family not in FAMILIES:
        raise TagError(f"family {family!r} is not one of {list(FAMILIES)}")
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX  # then refine_corners (edges)
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)


_DETECTORS: dict[str, object] = {}


def detect_tags(image: np.ndarray, family: str = "tag36h11") -> list[Detection]:
    """Tags in an rgb8 (H, W, 3) or mono8 (H, W) image."""
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(f"detect_tags needs a uint8 mono (H, W) or rgb (H, W, 3) image, got {img.dtype} {img.shape}")
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    if family not in _DETECTORS:
        _DETECTORS[family] = _detector(family)
    corners, ids, _ = _DETECTORS[family].detectMarkers(gray)
    if ids is None:
        return []
    return [Detection(int(i), *refine_corners(gray, np.asarray(c, dtype=float).reshape(4, 2)))
            for i, c in zip(ids.ravel(), corners)]


def tag_pose_candidates(corners_px, size: float, K, distortion=None) -> list[np.ndarray]:
    """The 4×4 poses of a tag of edge ``size`` [m] in the camera's optical frame that explain its
    four detected corners: IPPE-square's two solutions, best reprojection first. A small or distant
    tag is ambiguous — the two tilt the tag either way about the line of sight and fit about
    equally — so a caller with a prior on the tag's normal should choose between them."""
    import cv2

    n, rvecs, tvecs, _err = cv2.solvePnPGeneric(
        tag_corners(size), np.asarray(corners_px, dtype=float).reshape(4, 2), np.asarray(K, dtype=float).reshape(3, 3),
        None if distortion is None else np.asarray(distortion, dtype=float), flags=cv2.SOLVEPNP_IPPE_SQUARE)
    poses = [transform(t.ravel(), cv2.Rodrigues(r)[0]) for r, t in zip(rvecs[:n], tvecs[:n])
             if np.all(np.isfinite(t)) and float(t.ravel()[2]) > 0]
    if not poses:
        raise ValueError("PnP found no tag pose in front of the camera")
    return poses


def tag_pose_in_camera(corners_px, size: float, K, distortion=None) -> np.ndarray:
    """The best-reprojecting pose of :func:`tag_pose_candidates`; ValueError when there is none."""
    return tag_pose_candidates(corners_px, size, K, distortion)[0]
