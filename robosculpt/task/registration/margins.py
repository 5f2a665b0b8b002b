"""Critical margins inflated by the registration error: ``margin + k TRE_rms`` (issue 24, item 4).

The factor k. The burr keeps a critical structure's margin when the distance from the path to the
structure's nearest point, moved by the registration error e, stays above it. To first order that distance
changes by the component of e along the direction n from the structure to the path (the error across n
slides the point along the path's offset surface, changing the distance only to second order), and e is
Gaussian with Fitzpatrick & West's covariance Sigma (:func:`~robosculpt.task.registration.tre.tre_covariance`,
trace TRE_rms^2). So e . n ~ N(0, n^T Sigma n), and the margin holds with probability ``confidence`` when
inflated by Phi^{-1}(confidence) sqrt(n^T Sigma n). The path is not planned yet when the margins are set,
so n is taken as the worst direction (Sigma's largest eigenvalue, sigma_worst^2):

    margin + k TRE_rms,   k = Phi^{-1}(confidence) sigma_worst / TRE_rms,

which keeps the margin with at least ``confidence`` whichever side the path passes. k lies between
Phi^{-1}(c) / sqrt(3) (an isotropic error: 1.586 at 0.997, :func:`margin_factor`) and Phi^{-1}(c) (all of the
error along one axis: 2.748). Measured (the tests, 2 x 10^4 draws): a target 100 mm from the centroid of
8 scattered fiducials has sigma_worst = 1.23 TRE_rms / sqrt(3); with the isotropic k the path along that
direction kept its margin in 98.8 % of the draws, not 99.7 % (4 times the stated failure rate): hence the
directional k. Rejected too: the 3-D radius sqrt(chi2_3^{-1}(c) / 3) TRE_rms (2.155 at 0.997), which bounds
|e| of an isotropic error but is neither the distance's quantile nor safe for a strongly anisotropic one.

TRE_rms and Sigma of a structure are taken at its point nearest the cavity (where the margin binds:
:func:`~robosculpt.task.registration.tre.structure_tre`); the record also gives the largest TRE over the
structure. The Monte Carlo (:mod:`~robosculpt.task.registration.monte_carlo`) measures the probability that
the planned path keeps each original margin, with the structure's whole extent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import norm

from .rigid import RigidRegistration, register_fiducials
from .table import Fiducials
from .tre import expected_fre, predicted_tre, structure_tre, tre_covariance

__all__ = ["margin_factor", "directional_factor", "InflatedMargin", "MarginRecord", "inflate_margins"]


def margin_factor(confidence: float) -> float:
    """Phi^{-1}(confidence) / sqrt(3): the multiple of TRE_rms that covers an *isotropic* Gaussian error along
    one direction with probability ``confidence``; the smallest k of :func:`directional_factor`."""
    return float(norm.ppf(confidence) / math.sqrt(3))


def directional_factor(confidence: float, covariance: np.ndarray) -> float:
    """k = Phi^{-1}(confidence) sigma_worst / TRE_rms of an error of ``covariance`` (3, 3; m^2): k TRE_rms covers
    the error along every direction with probability >= ``confidence`` (module docstring)."""
    w = np.linalg.eigvalsh(covariance)
    return float(norm.ppf(confidence) * math.sqrt(w[-1] / np.sum(w)))


@dataclass(frozen=True)
class InflatedMargin:
    """One critical structure's margin, before and after the registration error.

    Attributes:
        name: The structure's name.
        margin: Its planned margin (m), as the task file gives it.
        tre: Predicted RMS TRE (m) at its point nearest the cavity.
        tre_largest: The largest predicted RMS TRE over its points (m).
        sigma_worst: The largest per-direction sigma (m) of the error there (Fitzpatrick & West's covariance).
        k: Phi^{-1}(confidence) sigma_worst / tre, :func:`directional_factor`.
        inflated: margin + k tre (m), the margin used in planning.
        nearest_point: The structure's point nearest the cavity (image coordinates, mm).
    """

    name: str
    margin: float
    tre: float
    tre_largest: float
    sigma_worst: float
    k: float
    inflated: float
    nearest_point: np.ndarray


@dataclass(frozen=True)
class MarginRecord:
    """What the registration did to the plan's margins, for the report.

    Attributes:
        registration: The fit (rotation, translation, FRE, residuals).
        fle: RMS FLE (m).
        expected_fre: sqrt(1 - 2/N) FLE (m): an FRE far above it flags a bad fiducial or wrong units.
        tre_cavity: Predicted RMS TRE (m) at the cavity's centroid.
        tre_cavity_largest: The largest over the cavity's points (m).
        confidence: Of each inflated margin.
        k_isotropic: :func:`margin_factor`, the smallest of the structures' k (an isotropic error).
        margins: One per critical structure, in order.
    """

    registration: RigidRegistration
    fle: float
    expected_fre: float
    tre_cavity: float
    tre_cavity_largest: float
    confidence: float
    k_isotropic: float
    margins: tuple[InflatedMargin, ...]

    @property
    def fre(self) -> float:
        """The fit's FRE (m)."""
        return self.registration.fre

    @property
    def inflated(self) -> tuple[float, ...]:
        """The inflated margins (m), in the structures' order."""
        return tuple(m.inflated for m in self.margins)

    def lines(self) -> list[str]:
        """The record as lines of text (mm), for a report."""
        out = [
            f"registration: {len(self.registration.residuals)} fiducials, FRE {self.fre * 1e3:.3f} mm "
            f"(expected {self.expected_fre * 1e3:.3f} mm from FLE {self.fle * 1e3:.3f} mm)",
            f"predicted TRE at the cavity: {self.tre_cavity * 1e3:.3f} mm RMS (largest {self.tre_cavity_largest * 1e3:.3f} mm)",
            f"margins inflated by k TRE: k = Phi^-1({self.confidence:g}) sigma_worst / TRE, the error along its worst "
            f"direction (isotropic: k = {self.k_isotropic:.3f})",
        ]
        out += [
            f"  {m.name}: {m.margin * 1e3:.3f} mm + {m.k:.3f} x {m.tre * 1e3:.3f} mm = {m.inflated * 1e3:.3f} mm"
            f" (TRE largest over it {m.tre_largest * 1e3:.3f} mm)"
            for m in self.margins
        ]
        return out


def inflate_margins(
    fiducials: Fiducials,
    structures: Sequence[tuple[str, ArrayLike, float]],
    cavity_mm: ArrayLike,
    *,
    registration: RigidRegistration | None = None,
) -> MarginRecord:
    """Each critical margin inflated by k TRE_rms at the structure (module docstring).

    Args:
        fiducials: The checked ``[registration]`` (its ``confidence`` sets k).
        structures: (name, points (K, 3) in image coordinates (mm), margin (m)) per critical structure.
        cavity_mm: The cavity's points (M, 3) in image coordinates (mm), e.g. its mesh vertices.
        registration: The fit, if already made (else made here).

    Returns:
        The inflated margins and the record of how (:class:`MarginRecord`).
    """
    fit = register_fiducials(fiducials) if registration is None else registration
    cav = np.asarray(cavity_mm, dtype=float).reshape(-1, 3)
    per_cavity = predicted_tre(fiducials.image, fiducials.fle, cav)
    centre = float(predicted_tre(fiducials.image, fiducials.fle, cav.mean(axis=0)))
    margins = []
    for name, points, margin in structures:
        s = structure_tre(fiducials.image, fiducials.fle, points, cav)
        cov = tre_covariance(fiducials.image, fiducials.fle, s.nearest_point)
        sigma_worst = float(np.sqrt(np.linalg.eigvalsh(cov)[-1]))
        k = directional_factor(fiducials.confidence, cov)
        inflated = float(margin) + k * s.nearest
        margins.append(InflatedMargin(name, float(margin), s.nearest, s.largest, sigma_worst, k, inflated, s.nearest_point))
    return MarginRecord(
        fit,
        fiducials.fle,
        expected_fre(fiducials.count, fiducials.fle),
        centre,
        float(per_cavity.max()),
        fiducials.confidence,
        margin_factor(fiducials.confidence),
        tuple(margins),
    )
