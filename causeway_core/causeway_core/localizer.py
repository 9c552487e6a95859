"""Object poses from AprilTags: the ROS-free core of ``causeway_ros tag_localizer``.

Per camera frame (``TagLocalizer.update``): each detected object tag gives the object's pose in
``link_base`` as T_base_object = T_base_camera · T_camera_tag · T_tag_object (the camera's pose
from ``camera_calibration.yaml``, the tag's from IPPE-square PnP, the mount from ``tags.yaml``).
The objects of the cell rest upright (the paper's cell fixes their orientations), so of the two
poses a small tag admits (IPPE's ambiguity) the upright one is taken, and the published orientation
is the yaw of that pose about link_base z; the position keeps the full rotation.

A measurement is refused — the object keeps its last pose and ages — when:
  * ``duplicate_tag``: one tag id is seen twice in a frame (two tags claim one object);
  * ``outside_workspace``: the position is outside the workspace box (scene.scene_bounds);
  * ``jump``: it is farther than ``max_jump_m`` from the tracked pose — unless
    ``jump_confirm_frames`` consecutive frames agree on the new place (the object was moved);
  * ``pnp_failed``: the solver found no pose in front of the camera;
  * ``occluded``: the tag's edges are not straight lines (``refine_corners``' residual above
    ``max_edge_residual_px``: something crosses the tag, such as a finger over the bowl's card).
Accepted measurements are smoothed (exponential, weight ``smoothing`` on the new one). Every pose
carries the time of its last accepted measurement; :meth:`TagLocalizer.poses` flags it stale
when older than ``stale_after_s``.

A camera on the flange (the wrist camera, ``camera_calibration.yaml`` parent ``link6``) is at a
different pose in every frame: T_base_camera = FK_link6(q(t)) · T_link6_camera, with q(t) the
joints at the frame's stamp t, interpolated from the measured joint states (:class:`JointHistory`);
a frame whose stamp the joint states do not bracket within ``max_skew_s`` is not used.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from causeway_core.tags import Detection, TagLayout, tag_pose_candidates

__all__ = ["JointHistory", "LocalizerConfig", "TagLocalizer", "TrackedPose", "yaw_of", "yaw_quat"]


@dataclass(frozen=True)
class LocalizerConfig:
    smoothing: float = 0.5  # weight of a new measurement in the exponential filter (1 = none)
    max_jump_m: float = 0.05  # a measurement farther than this from the tracked pose is refused ...
    jump_confirm_frames: int = 3  # ... unless this many consecutive frames agree on the new place
    stale_after_s: float = 2.0  # a pose not measured for longer is flagged stale (safety.yaml's stale_objects_s)
    max_edge_residual_px: float = 0.4  # clean tags in the sim: median 0.14, max 0.29 px

    def __post_init__(self):
        if not 0.0 < self.smoothing <= 1.0:
            raise ValueError(f"smoothing must be in (0, 1], got {self.smoothing}")
        if self.max_jump_m <= 0 or self.stale_after_s <= 0 or self.jump_confirm_frames < 1:
            raise ValueError("max_jump_m and stale_after_s must be > 0, jump_confirm_frames >= 1")


def yaw_of(R) -> float:
    """Heading [rad] of a rotation about link_base z: the angle of its x axis projected on xy
    (of its y axis when x points nearly straight up or down)."""
    R = np.asarray(R, dtype=float)
    x = R[:, 0]
    if math.hypot(x[0], x[1]) < 1e-6:
        return math.atan2(R[1, 1], R[0, 1]) - math.pi / 2
    return math.atan2(x[1], x[0])


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` about z."""
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


@dataclass
class TrackedPose:
    position: np.ndarray  # (3,) m, link_base
    yaw: float  # rad about link_base z
    last_seen: float  # s, the stamp of the last accepted measurement
    stale: bool = False
    _candidate: list = field(default_factory=list, repr=False)  # consecutive far measurements

    @property
    def orientation(self) -> np.ndarray:
        return yaw_quat(self.yaw)


class TagLocalizer:
    """Tracks the objects of ``layout`` from tag detections (module docstring)."""

    def __init__(self, layout: TagLayout, config: LocalizerConfig | None = None, bounds=None) -> None:
        if bounds is None:
            from causeway_core.scene import scene_bounds

            bounds = scene_bounds()
        self.layout = layout
        self.config = config or LocalizerConfig()
        self.bounds = tuple(tuple(float(v) for v in b) for b in bounds)
        self._by_id = {m.id: m for m in layout.objects.values()}
        self.tracks: dict[str, TrackedPose] = {}
        self.rejections: Counter = Counter()

    def measure(self, detection: Detection, T_base_camera: np.ndarray, K, D=None) -> tuple[np.ndarray, float]:
        """One tag's object pose in link_base: (position, yaw). Of PnP's two candidate poses, the
        one that keeps the object upright: its object z axis closest to link_base z."""
        mount = self._by_id[detection.id]
        T_object_tag_inv = np.linalg.inv(mount.pose)
        candidates = [np.asarray(T_base_camera, dtype=float) @ T_cam_tag @ T_object_tag_inv
                      for T_cam_tag in tag_pose_candidates(detection.corners, mount.size, K, D)]
        T = max(candidates, key=lambda c: c[2, 2])  # cos(object z, world z)
        return T[:3, 3].copy(), yaw_of(T[:3, :3])

    def update(self, detections: list[Detection], T_base_camera: np.ndarray, K, D, stamp: float) -> dict[str, str]:
        """Fold one frame's detections in; returns {object: 'accepted' | refusal cause}."""
        counts = Counter(d.id for d in detections)
        outcome: dict[str, str] = {}
        for d in detections:
            mount = self._by_id.get(d.id)
            if mount is None:
                continue  # a reference tag, or a tag this cell does not use
            name = mount.object
            if counts[d.id] > 1:
                outcome[name] = "duplicate_tag"
                continue
            if not d.edge_residual_px <= self.config.max_edge_residual_px:
                outcome[name] = "occluded"
                continue
            try:
                p, yaw = self.measure(d, T_base_camera, K, D)
            except ValueError:
                outcome[name] = "pnp_failed"
                continue
            if not all(lo <= v <= hi for v, (lo, hi) in zip(p, self.bounds)):
                outcome[name] = "outside_workspace"
                continue
            outcome[name] = self._fold(name, p, yaw, stamp)
        for cause in outcome.values():
            if cause != "accepted":
                self.rejections[cause] += 1
        return outcome

    def _fold(self, name: str, p: np.ndarray, yaw: float, stamp: float) -> str:
        cfg = self.config
        track = self.tracks.get(name)
        if track is None:
            self.tracks[name] = TrackedPose(p, yaw, stamp)
            return "accepted"
        if np.linalg.norm(p - track.position) > cfg.max_jump_m:
            cand = track._candidate
            if cand and np.linalg.norm(p - cand[-1][0]) > cfg.max_jump_m:
                cand.clear()  # the far measurements do not agree with each other
            cand.append((p, yaw))
            if len(cand) < cfg.jump_confirm_frames:
                return "jump"
            self.tracks[name] = TrackedPose(p, yaw, stamp)  # moved: start over at the new place
            return "accepted"
        track._candidate.clear()
        a = cfg.smoothing
        track.position = (1 - a) * track.position + a * p
        d_yaw = math.remainder(yaw - track.yaw, 2 * math.pi)
        track.yaw = math.remainder(track.yaw + a * d_yaw, 2 * math.pi)
        track.last_seen = stamp
        return "accepted"

    def poses(self, now: float) -> dict[str, TrackedPose]:
        """Every object seen so far, flagged stale when not measured for ``stale_after_s``."""
        for track in self.tracks.values():
            track.stale = now - track.last_seen > self.config.stale_after_s
        return dict(self.tracks)


class JointHistory:
    """The arm's recent joint states, to know where a camera on the flange was when a frame was
    taken: :meth:`at` interpolates linearly between the two samples around a stamp."""

    def __init__(self, horizon_s: float = 2.0, max_skew_s: float = 0.03) -> None:
        self.horizon_s = float(horizon_s)
        self.max_skew_s = float(max_skew_s)  # farthest a stamp may lie from the nearest sample
        self._samples: deque[tuple[float, np.ndarray]] = deque()

    @property
    def newest(self) -> float:
        """Stamp of the newest sample (-inf before the first)."""
        return self._samples[-1][0] if self._samples else -math.inf

    def add(self, stamp: float, q) -> None:
        q = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(q)):
            return  # a NaN joint reading is not a place the camera was
        if self._samples and stamp <= self._samples[-1][0]:
            if stamp < self._samples[-1][0] - self.horizon_s:
                self._samples.clear()  # the clock went back (a sim reset, a replayed bag): start over
            else:
                return  # out of order or repeated: keep the history monotonic
        self._samples.append((float(stamp), q))
        while self._samples and self._samples[0][0] < stamp - self.horizon_s:
            self._samples.popleft()

    def at(self, stamp: float) -> np.ndarray | None:
        """Joints at ``stamp``, or None when no sample lies within ``max_skew_s`` of it (none yet,
        the joint states stopped, or the frame is older than the history)."""
        s = self._samples
        if not s or stamp < s[0][0] - self.max_skew_s or stamp > s[-1][0] + self.max_skew_s:
            return None
        if stamp >= s[-1][0]:
            return s[-1][1].copy()
        if stamp <= s[0][0]:
            return s[0][1].copy()
        lo, hi = 0, len(s) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if s[mid][0] <= stamp else (lo, mid)
        (t0, q0), (t1, q1) = s[lo], s[hi]
        if min(stamp - t0, t1 - stamp) > self.max_skew_s:
            return None  # a gap in the joint states around the frame
        w = (stamp - t0) / (t1 - t0)
        return (1 - w) * q0 + w * q1

    def still(self, window_s: float, tol_rad: float) -> bool:
        """Whether the arm stood still (every joint within ``tol_rad``) over the last ``window_s``."""
        s = self._samples
        if not s or s[-1][0] - s[0][0] < window_s:
            return False
        recent = np.array([q for t, q in s if t >= s[-1][0] - window_s])
        return bool(np.all(recent.max(axis=0) - recent.min(axis=0) <= tol_rad))
