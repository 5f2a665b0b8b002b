"""The registration's part of a plan's verdict: predicted and sampled TRE, and each margin's probability.

:func:`registration_check` joins :func:`~robosculpt.task.registration.margins.inflate_margins` (what the
planner used) and the Monte Carlo (:mod:`~robosculpt.task.registration.monte_carlo`: what the planned path
achieves) into one :class:`RegistrationCheck`, whose :meth:`~RegistrationCheck.lines` a report prints and
whose :attr:`~RegistrationCheck.weakest` the verdict names (the structure least likely to keep its margin).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .margins import MarginRecord, inflate_margins
from .monte_carlo import DEFAULT_DRAWS, MarginCheck, draw_registrations, margin_probabilities, monte_carlo_tre
from .table import Fiducials

__all__ = ["RegistrationCheck", "registration_check"]


@dataclass(frozen=True)
class RegistrationCheck:
    """The registration's figures for a report.

    Attributes:
        record: FRE, predicted TRE, k and the inflated margins.
        sampled_tre_cavity: The Monte Carlo's RMS TRE at the cavity's centroid (m).
        sampled_tre: The Monte Carlo's RMS TRE at each structure's nearest point (m), in order.
        checks: Per structure, the probability that the path keeps its (original) margin.
        draws: D.
        seed: Of the draws.
    """

    record: MarginRecord
    sampled_tre_cavity: float
    sampled_tre: tuple[float, ...]
    checks: tuple[MarginCheck, ...]
    draws: int
    seed: int

    @property
    def weakest(self) -> MarginCheck | None:
        """The structure least likely to keep its margin (None without structures)."""
        return min(self.checks, key=lambda c: c.probability) if self.checks else None

    @property
    def prediction_error(self) -> float:
        """The largest relative gap between Fitzpatrick's prediction and the sampled RMS TRE, over the targets."""
        predicted = [self.record.tre_cavity, *(m.tre for m in self.record.margins)]
        sampled = [self.sampled_tre_cavity, *self.sampled_tre]
        return float(max(abs(p / s - 1) for p, s in zip(predicted, sampled, strict=True)))

    def lines(self) -> list[str]:
        """The record's lines, then the Monte Carlo's (mm)."""
        out = self.record.lines()
        out.append(
            f"Monte Carlo ({self.draws} draws, seed {self.seed}): TRE at the cavity {self.sampled_tre_cavity * 1e3:.3f} mm "
            f"(predicted within {self.prediction_error:.1%} at every target)"
        )
        out += ["  " + c.line() for c in self.checks]
        return out


def registration_check(
    fiducials: Fiducials,
    structures: Sequence[tuple[str, ArrayLike, float]],
    cavity_mm: ArrayLike,
    path_m: ArrayLike,
    burr_radius: float,
    *,
    draws: int = DEFAULT_DRAWS,
    seed: int = 0,
) -> RegistrationCheck:
    """Inflated margins and their Monte Carlo check against the planned path.

    Args:
        fiducials: The checked ``[registration]``.
        structures: (name, points (K, 3) in image coordinates (mm), original margin (m)) per critical structure.
        cavity_mm: The cavity's points (M, 3) in image coordinates (mm).
        path_m: (P, 3) the planned burr centre's samples in the robot's base frame (m).
        burr_radius: (m).
        draws: Of fiducial noise, >= 10^4 for the report.
        seed: Of the draws.
    """
    record = inflate_margins(fiducials, structures, cavity_mm)
    sample = draw_registrations(fiducials, draws, seed=seed, registration=record.registration)
    cav = np.asarray(cavity_mm, dtype=float).reshape(-1, 3)
    targets = np.vstack([cav.mean(axis=0), *(m.nearest_point for m in record.margins)])
    sampled = monte_carlo_tre(sample, targets)
    checks = margin_probabilities(sample, path_m, structures, burr_radius)
    return RegistrationCheck(record, float(sampled[0]), tuple(float(x) for x in sampled[1:]), checks, draws, seed)
