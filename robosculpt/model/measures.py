"""J_aug and the manipulability measures, in one place for the IK, the maps and the reports.

* :func:`augment`: the augmented Jacobian J_aug (5.32), the geometric Jacobian plus the
  row e_N^T that tracks the prismatic set-point (5.27)-(5.31);
* :func:`measures_batch`: singular values (descending) and the measures of section 6.1
  and 2.3.2 of J or J_aug, batched along axis 0:

  - mu1 = sqrt(det(M M^T)) = prod(sigma) (Yoshikawa; |det J_aug| for the square J_aug),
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

__all__ = ["JACOBIANS", "Measures", "augment", "measures_batch", "check_jacobian"]

#: Which Jacobian a measure is of: the 6xN geometric one (D.6), or J_aug (5.32).
JACOBIANS = ("geometric", "augmented")


def check_jacobian(jacobian: str) -> str:
    """Return ``jacobian`` if it names one of :data:`JACOBIANS`, else raise."""
    if jacobian not in JACOBIANS:
        raise InvalidInput("unknown Jacobian", field="jacobian", value=jacobian, expected="'geometric' or 'augmented'")
    return jacobian


def augment(J: np.ndarray) -> np.ndarray:
    """J_aug (5.32): the 6xN geometric Jacobian(s) with the row [0 ... 0 1] appended.

    Args:
        J: One Jacobian (6, N) or a stack (..., 6, N), linear rows first.

    Returns:
        (7, N) or (..., 7, N).
    """
    J = np.asarray(J, dtype=float)
    n = J.shape[-1]
    Ja = np.zeros(J.shape[:-2] + (7, n))
    Ja[..., :6, :] = J
    Ja[..., 6, n - 1] = 1.0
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


def measures_batch(J: np.ndarray, jacobian: str) -> Measures:
    """Measures of a stack of 6xN geometric Jacobians (K, 6, N), of J itself or of J_aug."""
    check_jacobian(jacobian)
    J = np.asarray(J, dtype=float)
    M = augment(J) if jacobian == "augmented" else J
    sigma = np.linalg.svd(M, compute_uv=False) if M.shape[0] else np.zeros((0,) + (min(M.shape[-2:]),))
    mu1 = np.prod(sigma, axis=-1)
    smax, smin = sigma[..., 0], sigma[..., -1]
    mu2 = np.divide(smin, smax, out=np.zeros_like(smin), where=smax > 0)
    return Measures(mu1, mu2, smin, sigma, jacobian)
