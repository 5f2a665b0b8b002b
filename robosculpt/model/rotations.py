"""Elementary rotations, skew matrices, the orientation error (appendix A, B.1) and the smallest rotation onto an axis.

All functions accept angles in radians. Batched variants take arrays of
angles and return stacks of shape ``(N, 3, 3)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validate import finite_number, finite_vector, numeric_array
from ..errors import InvalidInput

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "rot_x_batch",
    "rot_z_batch",
    "rpy_to_matrix",
    "matrix_to_rpy",
    "skew",
    "orientation_error",
    "orientation_error_matrix_L",
    "rotation_angle",
    "check_rotation",
    "rotation_from_spec",
    "minimal_rotation",
    "minimal_rotations",
]


def rot_x(angle: float) -> np.ndarray:
    """Rotation about x by ``angle`` rad, R_{x,angle} (B.1)."""
    angle = finite_number(angle, "angle")
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation about y by ``angle`` rad, R_{y,angle} (B.1)."""
    angle = finite_number(angle, "angle")
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation about z by ``angle`` rad, R_{z,angle} (B.1)."""
    angle = finite_number(angle, "angle")
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x_batch(angle: np.ndarray) -> np.ndarray:
    """Stack of rotations about x, shape ``(N, 3, 3)``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1] = c
    out[..., 1, 2] = -s
    out[..., 2, 1] = s
    out[..., 2, 2] = c
    return out


def rot_z_batch(angle: np.ndarray) -> np.ndarray:
    """Stack of rotations about z, shape ``(N, 3, 3)``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def rpy_to_matrix(rpy: ArrayLike) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) to a rotation: Rz(y) Ry(p) Rx(r)."""
    r, p, y = (float(v) for v in finite_vector(rpy, "rpy", 3))
    return rot_z(y) @ rot_y(p) @ rot_x(r)


#: Beyond |R[2, 0]| = sin|pitch| of this (|pitch| > 81.9 deg) :func:`matrix_to_rpy` leaves arcsin for atan2.
_NEAR_LOCK = 0.99
#: cos(pitch) below which a rotation is at the gimbal lock (float pi/2 has cos 6.1e-17): roll is 0 there.
_AT_LOCK = 1e-16


def matrix_to_rpy(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix`: URDF (roll, pitch, yaw) in rad of R = Rz(yaw) Ry(pitch) Rx(roll).

    Round trip ``rpy_to_matrix(matrix_to_rpy(R)) == R`` to ~5e-16 everywhere, the gimbal
    lock (pitch = +-pi/2) included:

    * ``|R[2, 0]| < 0.99`` (|pitch| < 81.9 deg): pitch = arcsin(-R20), roll and yaw by atan2
      of their own columns; arcsin is exact here (the formula every URDF written so far used:
      generated files keep their digits);
    * nearer the lock, arcsin loses up to sqrt(2 eps) (2e-8 rad; the former gimbal-lock
      switch at 1 - |R20| < 1e-12 lost up to 2.8e-6 rad), so pitch = atan2(-R20, hypot(R00, R10)),
      yaw = atan2(R10, R00) and roll from Rz(-yaw) R = Ry(pitch) Rx(roll), whose entries (1, 1)
      and (1, 2) are cos(roll) and -sin(roll) whatever the pitch: roll stays consistent with
      yaw even when cos(pitch) is tiny and yaw is set by rounding;
    * at the lock (cos(pitch) < 1e-16: pitch is float(+-pi/2)) only roll - yaw (or roll + yaw)
      exists: roll = 0 and yaw carries the rotation about the vertical axis (error < 2 cos(pitch)).

    Args:
        rotation: A 3x3 rotation matrix.

    Returns:
        (roll, pitch, yaw) in rad, shape (3,).
    """
    R = np.asarray(rotation, dtype=float)
    if abs(R[2, 0]) < _NEAR_LOCK:
        pitch = np.arcsin(-R[2, 0])
        roll = np.arctan2(R[2, 1], R[2, 2])
        yaw = np.arctan2(R[1, 0], R[0, 0])
        return np.array([roll, pitch, yaw])
    c = float(np.hypot(R[0, 0], R[1, 0]))
    pitch = np.arctan2(-R[2, 0], c)
    if c < _AT_LOCK:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    cy, sy = np.cos(yaw), np.sin(yaw)
    roll = np.arctan2(sy * R[0, 2] - cy * R[1, 2], cy * R[1, 1] - sy * R[0, 1])
    return np.array([roll, pitch, yaw])


def skew(v: ArrayLike) -> np.ndarray:
    """Skew-symmetric matrix S(v) with S(v) w = v x w."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def orientation_error(R_current: np.ndarray, R_desired: np.ndarray) -> np.ndarray:
    """Orientation error e_o of (A.27) (CONVENTIONS.md fixes the sign of (5.19)).

    ``e_o = 1/2 (x_e x x_d + y_e x y_d + z_e x z_d)``, which equals r sin(angle)
    of the rotation R_d R_e^T (5.17)-(5.18).

    Args:
        R_current: Current rotation R_e, (3, 3) or (N, 3, 3).
        R_desired: Desired rotation R_d, same shape.

    Returns:
        e_o in rad, shape (3,) or (N, 3).
    """
    Re = np.asarray(R_current)
    Rd = np.asarray(R_desired)
    return 0.5 * np.cross(Re, Rd, axis=-2).sum(axis=-1)


def orientation_error_matrix_L(R_current: np.ndarray, R_desired: np.ndarray) -> np.ndarray:
    """L of (5.21): ``1/2 (trace(R_d^T R_e) I - R_e R_d^T)`` (CONVENTIONS.md)."""
    Re = np.asarray(R_current)
    Rd = np.asarray(R_desired)
    return 0.5 * (np.trace(Rd.T @ Re) * np.eye(3) - Re @ Rd.T)


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation R_a^T R_b, for single rotations or stacks."""
    Ra = np.asarray(R_a)
    Rb = np.asarray(R_b)
    tr = np.einsum("...ij,...ij->...", Ra, Rb)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def check_rotation(matrix: object, field: str, tol: float = 1e-9) -> np.ndarray:
    """Return ``matrix`` as a (3, 3) array or raise if it is not a rotation."""
    R = numeric_array(matrix, field, "not a numeric 3x3 matrix")
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidInput("not a finite 3x3 matrix", field=field, value=R.tolist())
    ortho = float(np.abs(R.T @ R - np.eye(3)).max())
    if ortho > tol or np.linalg.det(R) < 0:
        raise InvalidInput(
            "not a rotation matrix",
            field=field,
            value=R.tolist(),
            expected=f"orthonormal with det +1 (|R^T R - I| = {ortho:.3g})",
        )
    return R


_AXES = {"x": rot_x, "y": rot_y, "z": rot_z}


def rotation_from_spec(spec: object, field: str) -> np.ndarray:
    """A rotation from a list of ``[axis, angle]`` pairs or a 3x3 matrix.

    ``[["y", a], ["z", b]]`` means Ry(a) Rz(b): the factors are multiplied
    left to right, as in R_s = R_{y,7pi/18} R_{z,pi/2} of section 4.2.
    """
    if isinstance(spec, (list, tuple)) and all(
        isinstance(p, (list, tuple)) and len(p) == 2 and isinstance(p[0], str) for p in spec
    ):
        R = np.eye(3)
        for k, (axis, angle) in enumerate(spec):
            if axis.lower() not in _AXES:
                raise InvalidInput("unknown rotation axis", field=f"{field}[{k}]", value=axis, expected="x, y or z")
            if isinstance(angle, bool) or not isinstance(angle, (int, float)) or not np.isfinite(angle):
                raise InvalidInput("angle must be a finite number (rad)", field=f"{field}[{k}]", value=angle)
            R = R @ _AXES[axis.lower()](float(angle))
        return R
    return check_rotation(spec, field)


def minimal_rotation(u: np.ndarray) -> np.ndarray:
    """The smallest rotation taking e_z onto ``u`` (3,, any length > 0): about e_z x u by acos(u_z)."""
    u = np.asarray(u, dtype=float)
    return minimal_rotations((u / np.linalg.norm(u))[None])[0]


def minimal_rotations(u: np.ndarray) -> np.ndarray:
    """The smallest rotations taking e_z onto the unit vectors u (N, 3): I + K + K^2 / (1 + u_z), K = [e_z x u]x;
    pi about x where u = -e_z."""
    n = len(u)
    K = np.zeros((n, 3, 3))
    K[:, 0, 2], K[:, 1, 2] = u[:, 0], u[:, 1]
    K[:, 2, 0], K[:, 2, 1] = -u[:, 0], -u[:, 1]
    R = np.eye(3) + K + (K @ K) / np.maximum(1.0 + u[:, 2], 1e-12)[:, None, None]
    R[u[:, 2] < -1.0 + 1e-12] = np.diag([1.0, -1.0, -1.0])
    return R
