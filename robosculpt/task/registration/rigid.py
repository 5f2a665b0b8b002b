"""Point-based rigid registration in closed form: the image (LPS, mm) placed at the robot (m).

The least-squares rotation R and translation t minimising sum_i |R a_i + t - b_i|^2 (a_i the image
fiducials in metres, b_i the robot's) are those of Arun, Huang & Blostein (1987), Horn (1987) and
Umeyama (1991): with the centred points, H = sum_i a_i' b_i'^T = U S V^T, and

    R = V diag(1, 1, s) U^T,  s = sign(det(V U^T)),   t = b_bar - R a_bar.

``s = -1`` means the best *orthogonal* fit is a reflection; Umeyama's sign correction then takes the
best proper rotation, which is right when the reflection is only noise on (nearly) coplanar fiducials
(the two fits then differ by 4 S_33 in the sum of squares, S_33 ~ 0). When the reflected fit is clearly
better (mirrored fiducials: an image flipped along one axis, or the points listed in a mirrored order),
no rotation fits and the registration is refused (:data:`REFLECTION_FACTOR`).

The map is ``x_robot = R (x_image * 1e-3) + t`` (:meth:`RigidRegistration.apply`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ...errors import InvalidInput
from .table import MM, Fiducials

__all__ = ["RigidRegistration", "register", "register_fiducials", "REFLECTION_FACTOR", "batched_rotations"]

#: Refused as a reflection: the best orthogonal fit has det -1 and the best rotation's RMS residual is more
#: than this many times the larger of the reflected fit's RMS residual and the FLE.
REFLECTION_FACTOR = 2.0
#: Residuals below this fraction of the fiducials' RMS spread are rounding, not a fit's error.
ROUNDING = 1e-10


@dataclass(frozen=True)
class RigidRegistration:
    """A rigid map from image coordinates (LPS, mm) to the robot's base frame (m).

    Attributes:
        rotation: R (3, 3), proper (det +1).
        translation: t (3,) (m): ``x_robot = R (x_image * 1e-3) + t``.
        fre: Fiducial registration error, the RMS of the residual distances (m).
        residuals: (N,) each fiducial's residual distance |R a_i + t - b_i| (m).
        reflected_fre: RMS residual (m) of the best reflection (the fit refused when much better).
    """

    rotation: np.ndarray
    translation: np.ndarray
    fre: float
    residuals: np.ndarray
    reflected_fre: float

    def apply(self, image_mm: ArrayLike) -> np.ndarray:
        """Points (..., 3) in image coordinates (mm) in the robot's base frame (m)."""
        return np.asarray(image_mm, dtype=float) * MM @ self.rotation.T + self.translation

    def inverse(self, robot_m: ArrayLike) -> np.ndarray:
        """Points (..., 3) of the robot's base frame (m) in image coordinates (mm)."""
        return (np.asarray(robot_m, dtype=float) - self.translation) @ self.rotation / MM


def batched_rotations(h: np.ndarray) -> np.ndarray:
    """The proper rotations R (..., 3, 3) maximising trace(R H) for cross-covariances H (..., 3, 3).

    H = sum_i a_i' b_i'^T (image side first); R = V diag(1, 1, sign det(V U^T)) U^T (Umeyama's correction).
    """
    u, _, vt = np.linalg.svd(h)
    v = np.swapaxes(vt, -1, -2)
    ut = np.swapaxes(u, -1, -2)
    sign = np.where(np.linalg.det(v @ ut) < 0, -1.0, 1.0)
    v = v.copy()
    v[..., :, 2] *= sign[..., None]
    return v @ ut


def register(image_mm: ArrayLike, robot_m: ArrayLike, *, fle: float = 0.0) -> RigidRegistration:
    """The least-squares rigid map of ``image_mm`` (N, 3; LPS, mm) onto ``robot_m`` (N, 3; m).

    Args:
        image_mm: Fiducials in image coordinates (mm).
        robot_m: The same fiducials in the robot's base frame (m), in the same order.
        fle: The fiducial localisation error (m), the noise scale below which a better reflected fit is
            still taken as noise (:data:`REFLECTION_FACTOR`).

    Raises:
        InvalidInput: the shapes differ, fewer than 3 points, or the fiducials are mirrored (no rotation
            fits them, a reflection does).
    """
    a = np.asarray(image_mm, dtype=float) * MM
    b = np.asarray(robot_m, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape != b.shape or a.shape[0] < 3:
        raise InvalidInput(
            "the fiducials must be two (N, 3) sets of the same N >= 3",
            field="robot_points",
            value=f"{np.shape(image_mm)} and {np.shape(robot_m)}",
            expected="as many robot points as image points, at least 3",
        )
    a_bar, b_bar = a.mean(axis=0), b.mean(axis=0)
    ac, bc = a - a_bar, b - b_bar
    h = ac.T @ bc
    u, s, vt = np.linalg.svd(h)
    det = float(np.linalg.det(vt.T @ u.T))
    rotation = batched_rotations(h)
    translation = b_bar - rotation @ a_bar
    residuals = np.linalg.norm(a @ rotation.T + translation - b, axis=1)
    fre = float(np.sqrt(np.mean(residuals**2)))
    # the best reflection: total - 2 (s1 + s2 + s3) when det < 0 (the unconstrained optimum), else total - 2 (s1 + s2 - s3)
    total = float(np.sum(ac**2) + np.sum(bc**2))
    other = total - 2 * (s[0] + s[1] + (s[2] if det < 0 else -s[2]))
    other_fre = float(np.sqrt(max(other, 0.0) / len(a)))
    # rounding: coplanar fiducials (three always are) fit a rotation and a reflection alike, both to ~1e-16 of their spread
    rounding = ROUNDING * float(np.sqrt(total / len(a)))
    if det < 0 and fre > REFLECTION_FACTOR * max(other_fre, fle, rounding):
        raise InvalidInput(
            "the fiducials are mirrored: a reflection fits them, no rotation does",
            field="robot_points",
            value=f"FRE {fre * 1e3:.3g} mm as a rotation, {other_fre * 1e3:.3g} mm as a reflection",
            expected="the same fiducials in the same order, image_points in LPS (an axis flipped?)",
        )
    return RigidRegistration(rotation, translation, fre, residuals, other_fre)


def register_fiducials(fiducials: Fiducials) -> RigidRegistration:
    """:func:`register` of checked fiducials, with their FLE as the reflection's noise scale."""
    return register(fiducials.image, fiducials.robot, fle=fiducials.fle)
