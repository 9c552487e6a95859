"""SO(3) and pose-error geometry of the return write (paper Sec. IV-A, Eq. 5 and 12-15).

Frames and conventions (DESIGN.md §6):

* Every vector and rotation here is in the world frame ``link_base``; positions in metres,
  angles in radians.
* A rotation increment ``w`` (rotation vector, rad) acts on the LEFT: ``R_next = so3_exp(w) @ R``.
  This is the policy's action convention, and it is why the rotational error is
  ``e_r = log(R* Rᵀ)^∨``: applying ``so3_exp(e_r)`` on the left of ``R`` gives exactly ``R*``.
* The end-effector frame is the gripper TCP; its approach axis is the frame's +z, so the world
  approach axis is ``ẑ_w = R @ [0, 0, 1]`` (the third column of ``R``).
* Quaternions are (x, y, z, w) as in the ROS messages.

Only numpy is imported, so this module is usable without torch or ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ChannelDirections",
    "angle_between",
    "approach_axis",
    "channel_directions",
    "hat",
    "matrix_from_quat_xyzw",
    "pose_error",
    "project_to_so3",
    "quat_xyzw_from_matrix",
    "roll_gain",
    "roll_offset",
    "so3_exp",
    "so3_log",
    "so3_log_batch",
    "split_orientation_error",
    "unit",
    "vee",
]

#: Approach axis of the TCP frame, expressed in that frame.
Z_AXIS = np.array([0.0, 0.0, 1.0])

# Below this rotation angle (rad) so3_exp / so3_log use second-order Taylor series.
_SMALL_ANGLE = 1e-6
# Above pi minus this (rad) so3_log recovers the axis from the symmetric part of R, where the
# antisymmetric part carries too little signal.
_NEAR_PI = 1e-3
# Orthonormality tolerance for rotation-matrix inputs (max abs entry of RᵀR − I).
_ORTHO_TOL = 1e-4


# --------------------------------------------------------------------------------------------
# Input checking
# --------------------------------------------------------------------------------------------


def _vec3(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _rot(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 rotation matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    ortho = np.max(np.abs(arr.T @ arr - np.eye(3)))
    if ortho > _ORTHO_TOL or np.linalg.det(arr) < 0.0:
        raise ValueError(
            f"{name} is not a rotation matrix (max |RᵀR − I| = {ortho:.2e}, det = "
            f"{np.linalg.det(arr):.4f})"
        )
    return arr


# --------------------------------------------------------------------------------------------
# so(3) <-> SO(3)
# --------------------------------------------------------------------------------------------


def hat(w) -> np.ndarray:
    """Skew-symmetric matrix ``[w]_×`` with ``hat(w) @ v == cross(w, v)``."""
    x, y, z = _vec3(w, "w")
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(W) -> np.ndarray:
    """Inverse of :func:`hat` (the ``(·)^∨`` of Eq. 5), using the antisymmetric part of ``W``."""
    W = np.asarray(W, dtype=float)
    if W.shape != (3, 3):
        raise ValueError(f"W must be 3x3, got shape {W.shape}")
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


def so3_exp(w) -> np.ndarray:
    """Rotation matrix ``Exp(w)`` of the rotation vector ``w`` (rad), by Rodrigues' formula.

    ``Exp(w) = I + a [w]_× + b [w]_×²`` with ``a = sin θ / θ`` and ``b = (1 − cos θ) / θ²``,
    ``θ = |w|``; below ``θ = 1e-6`` the Taylor series ``a = 1 − θ²/6``, ``b = 1/2 − θ²/24`` is
    used, so the map is smooth and exact through 0.
    """
    w = _vec3(w, "w")
    theta2 = float(w @ w)
    theta = math.sqrt(theta2)
    if theta < _SMALL_ANGLE:
        a = 1.0 - theta2 / 6.0
        b = 0.5 - theta2 / 24.0
    else:
        a = math.sin(theta) / theta
        b = (1.0 - math.cos(theta)) / theta2
    W = hat(w)
    return np.eye(3) + a * W + b * (W @ W)


def so3_log(R) -> np.ndarray:
    """Rotation vector ``log(R)^∨`` (rad) with angle in ``[0, π]``; inverse of :func:`so3_exp`.

    The angle is ``θ = atan2(|v|, (tr R − 1)/2)`` with ``v = vee(R)`` (``|v| = sin θ``), which is
    well conditioned over the whole range. Three regimes:

    * ``θ < 1e-6``: ``w = v · (1 + θ²/6)`` (Taylor of ``θ / sin θ``);
    * ``θ > π − 1e-3``: ``sin θ`` is too small to carry the axis, so the axis ``n`` is taken from
      the symmetric part ``(R + Rᵀ)/2 = cos θ I + (1 − cos θ) n nᵀ`` (largest diagonal column),
      with its sign chosen to agree with ``v`` (``v = sin θ · n``); at exactly ``θ = π`` either
      sign is a valid logarithm;
    * otherwise ``w = θ / sin θ · v``.
    """
    R = _rot(R, "R")
    v = vee(R)
    sin_theta = float(np.linalg.norm(v))
    cos_theta = 0.5 * (float(np.trace(R)) - 1.0)
    theta = math.atan2(sin_theta, cos_theta)
    if theta < _SMALL_ANGLE:
        return v * (1.0 + theta * theta / 6.0)
    if theta > math.pi - _NEAR_PI:
        S = 0.5 * (R + R.T)
        nnT = (S - cos_theta * np.eye(3)) / (1.0 - cos_theta)
        k = int(np.argmax(np.diag(nnT)))
        n = nnT[:, k] / math.sqrt(max(nnT[k, k], 1e-300))
        n /= np.linalg.norm(n)
        if float(n @ v) < 0.0:
            n = -n
        return theta * n
    return (theta / sin_theta) * v


def so3_log_batch(Rs) -> np.ndarray:
    """:func:`so3_log` of a stack of rotations ``Rs`` [M, 3, 3] -> [M, 3] (same formulas).

    Vectorised over the general and small-angle regimes; the few near-π entries go through the
    scalar :func:`so3_log`. Inputs are assumed to be rotations (not re-checked per entry).
    """
    Rs = np.asarray(Rs, dtype=float)
    if Rs.ndim != 3 or Rs.shape[1:] != (3, 3):
        raise ValueError(f"Rs must have shape [M, 3, 3], got {Rs.shape}")
    if not np.all(np.isfinite(Rs)):
        raise ValueError("Rs must be finite")
    v = 0.5 * np.stack(
        [Rs[:, 2, 1] - Rs[:, 1, 2], Rs[:, 0, 2] - Rs[:, 2, 0], Rs[:, 1, 0] - Rs[:, 0, 1]], axis=1
    )
    sin_theta = np.linalg.norm(v, axis=1)
    cos_theta = 0.5 * (np.trace(Rs, axis1=1, axis2=2) - 1.0)
    theta = np.arctan2(sin_theta, cos_theta)
    small = theta < _SMALL_ANGLE
    scale = np.where(small, 1.0 + theta * theta / 6.0, theta / np.where(small, 1.0, sin_theta + 1e-300))
    out = v * scale[:, None]
    for i in np.flatnonzero(theta > math.pi - _NEAR_PI):
        out[i] = so3_log(Rs[i])
    return out


def project_to_so3(M) -> np.ndarray:
    """Nearest rotation matrix to ``M`` in Frobenius norm (SVD with a det correction).

    Used for the chordal mean of rotations: ``project_to_so3(Σ R_i)``.
    """
    M = np.asarray(M, dtype=float)
    if M.shape != (3, 3) or not np.all(np.isfinite(M)):
        raise ValueError(f"M must be a finite 3x3 matrix, got shape {M.shape}")
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return U @ D @ Vt


def quat_xyzw_from_matrix(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w), ``w ≥ 0``, of the rotation matrix ``R``."""
    w = so3_log(R)
    theta = float(np.linalg.norm(w))
    if theta < _SMALL_ANGLE:
        xyz = 0.5 * w
    else:
        xyz = math.sin(0.5 * theta) * w / theta
    q = np.array([xyz[0], xyz[1], xyz[2], math.cos(0.5 * theta)])
    if q[3] < 0:  # θ a hair past π from rounding: -q is the same rotation with w ≥ 0
        q = -q
    return q / np.linalg.norm(q)


def matrix_from_quat_xyzw(q) -> np.ndarray:
    """Rotation matrix of the quaternion ``q = (x, y, z, w)`` (normalised here; must be nonzero)."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q must be a finite 4-vector (x, y, z, w), got {q}")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ValueError("q must be a nonzero quaternion")
    x, y, z, w = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# --------------------------------------------------------------------------------------------
# Return geometry (Eq. 5, 12-13) and the roll taper (Eq. 15)
# --------------------------------------------------------------------------------------------


def unit(v, eps: float = 1e-9) -> np.ndarray:
    """``v / |v|``, or the zero vector when ``|v| < eps`` (so a channel with no error pulls nowhere).

    This is how the unit directions u^p, u^⊥ of Eq. 9-10 are defined where the error vanishes.
    """
    v = _vec3(v, "v")
    n = float(np.linalg.norm(v))
    if n < eps:
        return np.zeros(3)
    return v / n


def approach_axis(R) -> np.ndarray:
    """World approach axis ``ẑ_w = R ẑ`` (Sec. IV-A, before Eq. 9): the TCP frame's +z column."""
    return _rot(R, "R") @ Z_AXIS


def angle_between(a, b) -> float:
    """Angle (rad, in [0, π]) between two nonzero 3-vectors, as ``atan2(|a×b|, a·b)``.

    This is the approach-axis error between two ẑ_w's used by the basin and the neighbourhood.
    """
    a = _vec3(a, "a")
    b = _vec3(b, "b")
    if np.linalg.norm(a) < 1e-12 or np.linalg.norm(b) < 1e-12:
        raise ValueError("angle_between needs nonzero vectors")
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


def pose_error(p_star, R_star, p, R) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 5: ``e_p = p* − p`` (m) and ``e_r = log(R* Rᵀ)^∨`` (rad), both in the world frame.

    ``so3_exp(e_r) @ R == R_star``: ``e_r`` is the left-multiplied rotation increment that takes
    the current orientation to the target, matching the policy's rotation-action convention.
    """
    p_star = _vec3(p_star, "p_star")
    p = _vec3(p, "p")
    R_star = _rot(R_star, "R_star")
    R = _rot(R, "R")
    return p_star - p, so3_log(R_star @ R.T)


def split_orientation_error(e_r, z_w) -> tuple[np.ndarray, float]:
    """Eq. 12-13: ``e_⊥ = e_r − (e_r·ẑ_w) ẑ_w`` and the signed roll ``r = e_r·ẑ_w``.

    ``e_⊥`` is the part of the rotational error that changes the approach direction; ``r`` (rad)
    is the roll about the current approach axis ``ẑ_w`` (normalised here; must be nonzero).
    By construction ``e_⊥ ⟂ ẑ_w`` and ``e_⊥ + r ẑ_w = e_r``.
    """
    e_r = _vec3(e_r, "e_r")
    z_w = _vec3(z_w, "z_w")
    n = float(np.linalg.norm(z_w))
    if n < 1e-9:
        raise ValueError("z_w must be a nonzero approach axis")
    z_w = z_w / n
    r = float(e_r @ z_w)
    return e_r - r * z_w, r


def roll_offset(R_reference, R) -> float:
    """Signed roll (rad) of ``R`` relative to ``R_reference`` about the current approach axis.

    Defined as ``−r`` with ``r`` the Eq. 13 roll error toward ``R_reference``, i.e. the amount
    by which ``R`` has been rolled (right-hand rule about ``+ẑ_w``) away from the reference:
    for ``R = Exp(ρ ẑ_w) R_reference`` it returns exactly ``ρ``. This is the perturbation sign
    of the paper's roll tolerance (+0.5 / −0.15 rad, Sec. III-B).
    """
    R = _rot(R, "R")
    e_r = so3_log(_rot(R_reference, "R_reference") @ R.T)
    _, r = split_orientation_error(e_r, R @ Z_AXIS)
    return -r


def roll_gain(r: float, alpha_max: float, kappa: float, eps: float) -> float:
    """Eq. 15 roll taper: ``α_r(r) = α_r^max · min(1, |r|/κ) · 1[|r| > ε]``.

    ``κ`` (rad, > 0) is the proportional band, ``ε`` (rad, ≥ 0) the dead band; ``α_r^max ≥ 0``.
    """
    for name, value in (("r", r), ("alpha_max", alpha_max), ("kappa", kappa), ("eps", eps)):
        if not math.isfinite(float(value)):
            raise ValueError(f"roll_gain: {name} must be finite, got {value}")
    if alpha_max < 0.0:
        raise ValueError(f"roll_gain: alpha_max must be >= 0, got {alpha_max}")
    if kappa <= 0.0:
        raise ValueError(f"roll_gain: kappa must be > 0, got {kappa}")
    if eps < 0.0:
        raise ValueError(f"roll_gain: eps must be >= 0, got {eps}")
    a = abs(float(r))
    if a <= eps:
        return 0.0
    return float(alpha_max) * min(1.0, a / float(kappa))


@dataclass(frozen=True)
class ChannelDirections:
    """Per-channel desired directions of Eq. 9-11 for the current pose, world frame.

    ``u_p = unit(e_p)`` (position, Eq. 9), ``u_perp = unit(e_⊥)`` (approach axis, Eq. 10),
    ``u_roll = sign(r) ẑ_w`` (roll, Eq. 11; zero when ``r == 0``). Each unit direction is the
    zero vector where its error vanishes. The errors themselves are kept for the status topic.
    """

    u_p: np.ndarray
    u_perp: np.ndarray
    u_roll: np.ndarray
    e_p: np.ndarray
    e_r: np.ndarray
    e_perp: np.ndarray
    r: float
    z_w: np.ndarray


def channel_directions(p_target, R_star, p, R) -> ChannelDirections:
    """Directions and errors of the position, approach-axis and roll channels (Eq. 5, 9-13).

    ``p_target`` is the current position target of the schedule (``p0`` of Eq. 17 during the
    pre-point phase, ``p*`` afterwards); ``R_star`` the orientation target; ``(p, R)`` the
    current TCP pose.
    """
    e_p, e_r = pose_error(p_target, R_star, p, R)
    z_w = approach_axis(R)
    e_perp, r = split_orientation_error(e_r, z_w)
    u_roll = np.sign(r) * z_w if r != 0.0 else np.zeros(3)
    return ChannelDirections(
        u_p=unit(e_p),
        u_perp=unit(e_perp),
        u_roll=u_roll,
        e_p=e_p,
        e_r=e_r,
        e_perp=e_perp,
        r=r,
        z_w=z_w,
    )
