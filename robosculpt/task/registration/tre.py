"""The predicted target registration error of Fitzpatrick, West & Maurer (1998), and its covariance.

Fitzpatrick, West & Maurer, "Predicting error in rigid-body point-based registration", IEEE TMI
17(5):694-702 (1998), to first order in FLE / (fiducial spread), for N fiducials with independent,
isotropic, zero-mean localisation errors of RMS FLE (3-D):

    <TRE^2(r)> = FLE^2 / N (1 + (1/3) sum_k d_k^2 / f_k^2),        <FRE^2> = (1 - 2/N) FLE^2,

with d_k the target's distance from the k-th principal axis of the fiducials (through their centroid)
and f_k the RMS distance of the fiducials from that axis. The same first-order analysis gives the error's
covariance (Fitzpatrick & West 2001, "The distribution of target registration error in rigid-body
point-based registration", IEEE TMI 20(9)): with sigma^2 = FLE^2 / 3 per axis, the translation error of
the centroid has covariance sigma^2 / N I, the rotation error theta (independent of it) has, in the
principal frame, variances sigma^2 / (N f_k^2), and the target's error theta x r + delta adds up to

    Sigma(r) = sigma^2 / N I + [r]x C [r]x^T,   C = Q diag(sigma^2 / (N f_k^2)) Q^T,

whose trace is the formula above. Both are in the image frame's axes (metres); the robot frame's
covariance is R Sigma R^T. Targets are given in image coordinates (LPS, mm).

A critical structure is a set of points: :func:`structure_tre` gives the TRE at its point nearest the
cavity (where its margin binds: the structure's use in planning), at its centroid, and the largest over
its points (TRE grows away from the fiducials' centroid, so the largest is at its far end and is a bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .table import MM

__all__ = [
    "FiducialLayout",
    "fiducial_layout",
    "predicted_tre",
    "tre_covariance",
    "expected_fre",
    "StructureTRE",
    "structure_tre",
]


@dataclass(frozen=True)
class FiducialLayout:
    """The fiducials' principal axes, in the image frame (metres).

    Attributes:
        centroid: (3,) the fiducials' centroid (m, image axes).
        axes: (3, 3) the principal axes as columns (the centred points' right singular vectors).
        f2: (3,) the mean squared distance of the fiducials from each axis (m^2), f_k^2.
        count: N.
    """

    centroid: np.ndarray
    axes: np.ndarray
    f2: np.ndarray
    count: int


def fiducial_layout(image_mm: ArrayLike) -> FiducialLayout:
    """The principal axes of the fiducials ``image_mm`` (N, 3; LPS, mm) and their RMS distances from them."""
    a = np.asarray(image_mm, dtype=float) * MM
    centroid = a.mean(axis=0)
    _, _, vt = np.linalg.svd(a - centroid)
    local = (a - centroid) @ vt.T  # coordinates along the axes
    sq = local**2
    f2 = np.array([np.mean(sq[:, 1] + sq[:, 2]), np.mean(sq[:, 0] + sq[:, 2]), np.mean(sq[:, 0] + sq[:, 1])])
    return FiducialLayout(centroid, vt.T, f2, len(a))


def predicted_tre(image_mm: ArrayLike, fle: float, targets_mm: ArrayLike) -> np.ndarray:
    """Fitzpatrick's RMS TRE (m) at each target.

    Args:
        image_mm: (N, 3) fiducials in image coordinates (mm).
        fle: RMS fiducial localisation error (m).
        targets_mm: (..., 3) targets in image coordinates (mm).

    Returns:
        (...) sqrt(<TRE^2>) at each target (m).
    """
    lay = fiducial_layout(image_mm)
    r = (np.asarray(targets_mm, dtype=float) * MM - lay.centroid) @ lay.axes
    sq = r**2
    d2 = np.stack([sq[..., 1] + sq[..., 2], sq[..., 0] + sq[..., 2], sq[..., 0] + sq[..., 1]], axis=-1)
    return np.asarray(np.sqrt(fle**2 / lay.count * (1 + np.sum(d2 / lay.f2, axis=-1) / 3)))


def tre_covariance(image_mm: ArrayLike, fle: float, targets_mm: ArrayLike) -> np.ndarray:
    """The first-order covariance (..., 3, 3) (m^2, image axes) of the target error; its trace is <TRE^2>."""
    lay = fiducial_layout(image_mm)
    sigma2 = fle**2 / 3
    c = lay.axes @ np.diag(sigma2 / (lay.count * lay.f2)) @ lay.axes.T
    r = np.asarray(targets_mm, dtype=float) * MM - lay.centroid
    cross = np.zeros((*r.shape[:-1], 3, 3))
    cross[..., 0, 1], cross[..., 0, 2], cross[..., 1, 2] = -r[..., 2], r[..., 1], -r[..., 0]
    cross[..., 1, 0], cross[..., 2, 0], cross[..., 2, 1] = r[..., 2], -r[..., 1], r[..., 0]
    return np.asarray(sigma2 / lay.count * np.eye(3) + cross @ c @ np.swapaxes(cross, -1, -2))


def expected_fre(count: int, fle: float) -> float:
    """sqrt(<FRE^2>) = sqrt(1 - 2/N) FLE (m), Fitzpatrick et al.'s expected FRE of N fiducials."""
    return float(np.sqrt(max(1 - 2 / count, 0.0)) * fle)


@dataclass(frozen=True)
class StructureTRE:
    """The predicted RMS TRE (m) over one critical structure.

    Attributes:
        nearest: At the structure's point nearest the cavity (the one its margin is planned at).
        nearest_point: That point (image coordinates, mm).
        centroid: At the structure's centroid.
        largest: The largest over its points (a bound for any of them).
    """

    nearest: float
    nearest_point: np.ndarray
    centroid: float
    largest: float


def structure_tre(image_mm: ArrayLike, fle: float, structure_mm: ArrayLike, cavity_mm: ArrayLike) -> StructureTRE:
    """:class:`StructureTRE` of the structure's points ``structure_mm`` (K, 3) near the cavity ``cavity_mm``.

    Args:
        image_mm: (N, 3) fiducials (image coordinates, mm).
        fle: RMS FLE (m).
        structure_mm: (K, 3) the structure's points (its mesh vertices or voxel centres; image, mm).
        cavity_mm: (M, 3) the cavity's points (or one point), image, mm: the structure's nearest point is
            the one nearest any of them.
    """
    pts = np.asarray(structure_mm, dtype=float).reshape(-1, 3)
    cav = np.asarray(cavity_mm, dtype=float).reshape(-1, 3)
    gaps, _ = cKDTree(cav).query(pts)
    nearest = pts[int(np.argmin(gaps))]
    per_point = predicted_tre(image_mm, fle, pts)
    at_nearest, at_centroid = predicted_tre(image_mm, fle, np.stack([nearest, pts.mean(axis=0)]))
    return StructureTRE(float(at_nearest), nearest.copy(), float(at_centroid), float(per_point.max()))
