"""The registration error by sampling: fiducial noise drawn, the fiducials re-registered each time (issue 24, item 4).

The nominal fit (R0, t0) is taken as the truth: the robot-side fiducials it predicts, R0 a_i + t0, are
perturbed by isotropic Gaussian noise of per-axis sigma = FLE / sqrt(3) (so that the 3-D RMS is FLE) and
re-registered to the image fiducials, which stay fixed. The noise is put on the robot side because that
is where it is in metres and where a perturbed map is compared with the planned path (also in the robot's
frame); for a rigid fit, noise on the image side gives the same TRE distribution up to the rotation R0 (and
Fitzpatrick's FLE is the two sides' errors combined). The draws are registered all at once: the cross-
covariances H_d (D, 3, 3) by one einsum, their rotations by numpy's batched SVD with Umeyama's sign
correction (:func:`~robosculpt.task.registration.rigid.batched_rotations`).

Margin check. For a critical structure (points in image coordinates, mm) and the planned burr path (the
burr centre's samples in the robot's frame, m), a draw keeps the margin when

    min_{j, i} |T_d(s_j) - p_i| - burr_radius >= margin

(the original, not inflated, margin). The path's samples go into a KD-tree once; per draw only the
structure's points that can be its nearest are queried: those whose nominal distance is within 2 D_max of
the nominal minimum, D_max a bound on the displacement of any structure point over all draws (a point farther
than that cannot overtake the nominal nearest one): |(R_d - R_0)(s - c)| + |T_d(c) - T_0(c)| <=
||R_d - R_0||_F max_s |s - c| + |T_d(c) - T_0(c)|, c the structure's centroid. The same bound keeps only the
path samples within 2 D_max of the nominal minimum from a candidate, and every query stops beyond
d0_min + D_max (no draw's minimum is farther: the nominal nearest pair moves by at most D_max). Most draws need
no query at all: a draw's minimum is at least d0_min - D_d (D_d its own bound) and at most the moved nominal
nearest point's distance, so a draw whose lower bound keeps the margin, or whose upper bound breaks it, is decided.
The distance is to the path's samples, which exceeds the distance to the polyline through them by at most
h / 2 for a sample spacing h (0.5 um at 1 mm/s and 1 kHz).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ...errors import InvalidInput
from .rigid import RigidRegistration, batched_rotations, register_fiducials
from .table import MM, Fiducials

__all__ = [
    "Draws",
    "draw_registrations",
    "target_errors",
    "monte_carlo_tre",
    "MarginCheck",
    "margin_probability",
    "margin_probabilities",
    "DEFAULT_DRAWS",
]

#: Fewest draws of a margin check (issue 24: >= 10^4).
DEFAULT_DRAWS = 10_000
#: Draws registered at once (bounds the memory of a structure's mapped points: chunk x K x 3 floats).
CHUNK = 2_000


@dataclass(frozen=True)
class Draws:
    """Perturbed registrations: each draw's rotation and translation (image mm -> robot m).

    Attributes:
        rotations: (D, 3, 3).
        translations: (D, 3) (m).
        nominal: The fit taken as the truth.
        seed: The generator's seed.
    """

    rotations: np.ndarray
    translations: np.ndarray
    nominal: RigidRegistration
    seed: int

    @property
    def count(self) -> int:
        """D, the number of draws."""
        return int(self.rotations.shape[0])

    def apply(self, image_mm: ArrayLike, sl: slice = slice(None)) -> np.ndarray:
        """Points (K, 3; image mm) mapped by the draws ``sl``: (D', K, 3) in the robot's frame (m)."""
        a = np.asarray(image_mm, dtype=float).reshape(-1, 3) * MM
        return np.asarray(np.matmul(a, np.swapaxes(self.rotations[sl], 1, 2)) + self.translations[sl, None, :])


def draw_registrations(
    fiducials: Fiducials, draws: int = DEFAULT_DRAWS, *, seed: int = 0, registration: RigidRegistration | None = None
) -> Draws:
    """``draws`` re-registrations of the fiducials under robot-side noise of RMS ``fiducials.fle`` (module docstring).

    Args:
        fiducials: The checked ``[registration]``.
        draws: D, >= 1.
        seed: Of numpy's default generator.
        registration: The nominal fit, if already made.
    """
    if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
        raise InvalidInput("must be a positive integer", field="draws", value=draws)
    fit = register_fiducials(fiducials) if registration is None else registration
    rng = np.random.default_rng(seed)
    a = fiducials.image * MM
    a_bar = a.mean(axis=0)
    ac = a - a_bar
    truth = a @ fit.rotation.T + fit.translation
    noisy = truth[None] + rng.normal(scale=fiducials.fle / np.sqrt(3), size=(draws, *a.shape))
    b_bar = noisy.mean(axis=1)
    h = np.matmul(ac.T, noisy - b_bar[:, None, :])
    rotations = batched_rotations(h)
    translations = b_bar - rotations @ a_bar
    return Draws(rotations, translations, fit, seed)


def target_errors(draws: Draws, targets_mm: ArrayLike) -> np.ndarray:
    """Each draw's error at each target, T_d(r) - T_0(r): (D, M, 3) in the robot's frame (m)."""
    return draws.apply(targets_mm) - draws.nominal.apply(np.asarray(targets_mm, dtype=float).reshape(-1, 3))[None]


def monte_carlo_tre(draws: Draws, targets_mm: ArrayLike) -> np.ndarray:
    """The sampled RMS TRE (m) at each target (M,), sqrt(mean_d |T_d(r) - T_0(r)|^2)."""
    targets = np.asarray(targets_mm, dtype=float).reshape(-1, 3)
    nominal = draws.nominal.apply(targets)
    total = np.zeros(len(targets))
    for start in range(0, draws.count, CHUNK):  # (chunk, M, 3) at a time: M may be a mesh's vertices
        total += np.sum((draws.apply(targets, slice(start, start + CHUNK)) - nominal) ** 2, axis=(0, 2))
    return np.asarray(np.sqrt(total / draws.count))


@dataclass(frozen=True)
class MarginCheck:
    """The sampled probability that the planned path keeps one structure's margin.

    Attributes:
        name: The structure.
        margin: Its original margin (m).
        burr_radius: (m).
        nominal_clearance: min distance - burr radius (m) under the nominal registration.
        probability: Fraction of draws whose clearance is >= margin.
        stderr: Its binomial standard error, sqrt(p (1 - p) / D).
        clearances: (D,) each draw's clearance (m): exact where the bounds left it open; a lower bound where they
            keep the margin, an upper bound where they break it (the probability counts the same either way).
        candidates: How many of the structure's points could be the nearest (those queried per draw).
    """

    name: str
    margin: float
    burr_radius: float
    nominal_clearance: float
    probability: float
    stderr: float
    clearances: np.ndarray
    candidates: int

    def line(self) -> str:
        """One line (mm) for a report."""
        return (
            f"{self.name}: the path keeps its {self.margin * 1e3:.3f} mm margin in {self.probability:.2%} of "
            f"{len(self.clearances)} registrations (+/- {self.stderr:.2%}; "
            f"nominal clearance {self.nominal_clearance * 1e3:.3f} mm)"
        )


def margin_probability(
    draws: Draws, path_m: ArrayLike, structure_mm: ArrayLike, margin: float, burr_radius: float, *, name: str = "critical"
) -> MarginCheck:
    """The probability (over ``draws``) that the burr path keeps ``margin`` from the structure (module docstring).

    Args:
        draws: The perturbed registrations.
        path_m: (P, 3) the burr centre's samples in the robot's base frame (m).
        structure_mm: (K, 3) the structure's points in image coordinates (mm).
        margin: The original margin (m).
        burr_radius: The burr's radius (m).
        name: For the record.
    """
    path = np.asarray(path_m, dtype=float).reshape(-1, 3)
    pts = np.asarray(structure_mm, dtype=float).reshape(-1, 3)
    if len(path) == 0 or len(pts) == 0:
        raise InvalidInput("needs points", field="path" if len(path) == 0 else name, value=0, expected=">= 1 point")
    tree = cKDTree(path)
    nominal = draws.nominal.apply(pts)
    d0, _ = tree.query(nominal)
    # D_max bounded per draw about the structure's centroid c: |(R_d - R_0)(s - c)| + |T_d(c) - T_0(c)|
    centre = pts.mean(axis=0)
    reach = float(np.max(np.linalg.norm(pts - centre, axis=1))) * MM
    turn = np.sqrt(np.sum((draws.rotations - draws.nominal.rotation) ** 2, axis=(1, 2)))  # Frobenius >= spectral
    shift = np.linalg.norm(draws.apply(centre)[:, 0] - draws.nominal.apply(centre), axis=1)
    worst = float(np.max(turn * reach + shift))
    band = d0.min() + 2 * worst
    keep = np.flatnonzero(d0 <= band)
    # each draw bounded first: its minimum lies within D_d of the nominal one (D_d its own displacement bound), and
    # is at most the nominal nearest point's distance after the move; only the draws the bounds leave undecided
    # are queried, point by point
    disp = turn * reach + shift
    lower = d0.min() - disp
    upper, _ = tree.query(draws.apply(pts[int(np.argmin(d0))])[:, 0])
    closest = np.where(upper - burr_radius < margin, upper, lower)  # decided: broken (an upper bound), kept (a lower)
    open_ = np.flatnonzero((lower - burr_radius < margin) & (upper - burr_radius >= margin))
    if open_.size:
        # the same bound the other way: only path samples within the band of a candidate can be a draw's nearest
        near, _ = cKDTree(nominal[keep]).query(path, distance_upper_bound=band * (1 + 1e-9))
        local = cKDTree(path[near <= band * (1 + 1e-9)])
        # every draw's minimum is at most d0_min + D_max (the nominal pair moved): farther queries may stop early
        reach_up = (d0.min() + worst) * (1 + 1e-9) + 1e-12
        for start in range(0, open_.size, CHUNK):
            rows = open_[start : start + CHUNK]
            moved = np.matmul(pts[keep] * MM, np.swapaxes(draws.rotations[rows], 1, 2)) + draws.translations[rows, None, :]
            gaps, _ = local.query(moved.reshape(-1, 3), distance_upper_bound=reach_up)
            closest[rows] = gaps.reshape(len(rows), len(keep)).min(axis=1)
    clearances = closest - burr_radius
    p = float(np.mean(clearances >= margin))
    return MarginCheck(
        name,
        float(margin),
        float(burr_radius),
        float(d0.min() - burr_radius),
        p,
        float(np.sqrt(p * (1 - p) / draws.count)),
        clearances,
        len(keep),
    )


def margin_probabilities(
    draws: Draws, path_m: ArrayLike, structures: Sequence[tuple[str, ArrayLike, float]], burr_radius: float
) -> tuple[MarginCheck, ...]:
    """:func:`margin_probability` of each (name, points (K, 3) image mm, margin m) structure."""
    return tuple(margin_probability(draws, path_m, pts, margin, burr_radius, name=name) for name, pts, margin in structures)
