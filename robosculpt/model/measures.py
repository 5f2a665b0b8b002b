"""J_aug and the manipulability measures, in one place for the IK, the maps and the reports.

* :func:`augment`: the augmented Jacobian J_aug (5.32), the geometric Jacobian plus the
  row e_N^T that tracks the prismatic set-point (5.27)-(5.31);
* :func:`measures_batch`: singular values (descending) and the measures of section 6.1
  and 2.3.2 of J or J_aug, batched along axis 0:

  - mu1 = sqrt(det(M M^T)) (Yoshikawa): prod(sigma) when M has no more rows than joints,
    |det J_aug| for the square J_aug, 0 when M has more rows than joints,
  - mu2 = sigma_min / sigma_max (inverse condition number),
  - mu3 = sigma_min;

  the condition number sigma_max / sigma_min (inf where sigma_min = 0) is
  :meth:`Measures.condition`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InvalidInput

__all__ = ["JACOBIANS", "SPACES", "SVD_METHODS", "Measures", "augment", "measures_batch", "check_jacobian", "task_rows"]

#: Which Jacobian a measure is of: the 6xN geometric one (D.6), or J_aug (5.32).
JACOBIANS = ("geometric", "augmented")
#: Which task rows of J a measure uses (as the Robotics Toolbox's ``axes``): all six, linear, angular.
SPACES = {"full": slice(0, 6), "position": slice(0, 3), "orientation": slice(3, 6)}


def task_rows(J: np.ndarray, space: str) -> np.ndarray:
    """The rows of the 6xN Jacobian(s) that ``space`` selects (``full``, ``position``, ``orientation``)."""
    if space not in SPACES:
        raise InvalidInput("unknown task space", field="space", value=space, expected="full, position or orientation")
    return np.asarray(J)[..., SPACES[space], :]


def check_jacobian(jacobian: str) -> str:
    """Return ``jacobian`` if it names one of :data:`JACOBIANS`, else raise."""
    if jacobian not in JACOBIANS:
        raise InvalidInput("unknown Jacobian", field="jacobian", value=jacobian, expected="'geometric' or 'augmented'")
    return jacobian


def augment(J: np.ndarray) -> np.ndarray:
    """J_aug (5.32): the Jacobian(s) with the row [0 ... 0 1] of the last (clearance) joint appended.

    Args:
        J: One Jacobian (m, N) or a stack (..., m, N), linear rows first (m = 6 for the full pose).

    Returns:
        (m + 1, N) or (..., m + 1, N).
    """
    J = np.asarray(J, dtype=float)
    m, n = J.shape[-2], J.shape[-1]
    Ja = np.zeros(J.shape[:-2] + (m + 1, n))
    Ja[..., :m, :] = J
    Ja[..., m, n - 1] = 1.0
    return Ja


@dataclass(frozen=True)
class Measures:
    """mu1, mu2, mu3 and the singular values (descending) of J or J_aug, batched along axis 0.

    Attributes:
        mu1: Yoshikawa's measure, prod(sigma).
        mu2: sigma_min / sigma_max (0 where sigma_max = 0).
        mu3: sigma_min.
        sigma: singular values, (..., 6) or (..., 7).
        jacobian: ``"geometric"`` or ``"augmented"``.
    """

    mu1: Any
    mu2: Any
    mu3: Any
    sigma: np.ndarray
    jacobian: str

    def condition(self) -> np.ndarray:
        """sigma_max / sigma_min, inf where sigma_min = 0."""
        sigma = self.sigma
        smin = sigma[..., -1]
        with np.errstate(divide="ignore"):
            return np.where(smin > 0, sigma[..., 0] / np.where(smin > 0, smin, 1.0), np.inf)


#: How :func:`measures_batch` computes singular values: LAPACK's SVD one matrix at a time, or the
#: batched one-sided Jacobi kernel of :mod:`robosculpt.model._kernels` (the workspace maps).
SVD_METHODS = ("lapack", "jacobi")

#: Sweeps after which the Jacobi kernel gives up (7x7 Jacobians converge in about 7).
MAX_SWEEPS = 40


def measures_batch(J: np.ndarray, jacobian: str, space: str = "full", method: str = "lapack") -> Measures:
    """Measures of a stack of 6xN geometric Jacobians (K, 6, N): of J's rows of ``space``, or of J_aug.

    mu1 = sqrt(det(M M^T)) (Yoshikawa), which is prod(sigma) when M (m x N) has m <= N and 0 when
    it has more rows than joints (M M^T is then singular).

    Args:
        J: (K, 6, N) geometric Jacobians, linear rows first.
        jacobian: ``"geometric"`` (the rows of ``space``) or ``"augmented"`` (those rows and e_N^T, (5.32)).
        space: ``full``, ``position`` or ``orientation``.
        method: ``"lapack"`` (:func:`numpy.linalg.svd`) or ``"jacobi"`` (the batched kernel; it agrees
            with LAPACK to a few eps of sigma_max, and is more accurate where sigma_min is small).

    Raises:
        InvalidInput: J holds a NaN or an infinity (``"jacobi"``).
        ConvergenceError: the Jacobi rotations did not converge within :data:`MAX_SWEEPS` sweeps.
    """
    check_jacobian(jacobian)
    if method not in SVD_METHODS:
        raise InvalidInput("unknown singular-value method", field="method", value=method, expected="'lapack' or 'jacobi'")
    J = np.asarray(J, dtype=float)
    M = task_rows(J, space)
    rows, cols = M.shape[-2] + (jacobian == "augmented"), M.shape[-1]
    if method == "jacobi":
        sigma = _jacobi_sigma(J, space, jacobian == "augmented")
    else:
        M = augment(M) if jacobian == "augmented" else M
        sigma = np.linalg.svd(M, compute_uv=False) if M.shape[0] else np.zeros((0,) + (min(M.shape[-2:]),))
    mu1 = np.prod(sigma, axis=-1) if rows <= cols else np.zeros(sigma.shape[:-1])
    smax, smin = sigma[..., 0], sigma[..., -1]
    mu2 = np.divide(smin, smax, out=np.zeros_like(smin), where=smax > 0)
    return Measures(mu1, mu2, smin, sigma, jacobian)


def _jacobi_sigma(J: np.ndarray, space: str, augmented: bool) -> np.ndarray:
    """Singular values (K, min(rows, N)) of the stack J (K, 6, N) by the batched Jacobi kernel."""
    from ..errors import ConvergenceError
    from ._kernels import jacobi_singular_values

    J = np.ascontiguousarray(J.reshape(-1, 6, J.shape[-1]))
    if not np.isfinite(J).all():
        k = int(np.flatnonzero(~np.isfinite(J).all(axis=(1, 2)))[0])
        raise InvalidInput("a Jacobian is not finite", field=f"jacobian[{k}]", expected="finite entries")
    rows = SPACES[space]
    width = min(rows.stop - rows.start + augmented, J.shape[-1])
    sigma = np.empty((J.shape[0], width))
    failed = jacobi_singular_values(
        jacobian=J, row_start=rows.start, row_stop=rows.stop, augmented=augmented, max_sweeps=MAX_SWEEPS, sigma=sigma
    )
    if failed:
        raise ConvergenceError(
            f"the singular values did not converge in {MAX_SWEEPS} sweeps", field="jacobian", value=f"{failed} of {J.shape[0]}"
        )
    return sigma
