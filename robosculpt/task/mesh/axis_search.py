"""The tool axis for any cavity: an iterative search for clearance (issue 14; the thesis's 7.2).

The thesis's geometric law (4.4)-(4.7) tilts the tool away from the cone's wall in closed form. For
any cavity the axis is searched instead. At keyframes every ``key_step`` seconds along the path, each
candidate axis d (into the cavity) within the inclination bound phi_max of -z_s is scored by the
clearance of the shaft, a capsule along -d from where it leaves the burr (the burr's radius r from
its centre c) to ``shaft_length`` from c:

    c_shaft(d) = min over the shaft's axis of (distance to the bone) - shaft_radius
    c_crit(d)  = min over the burr's centre and the shaft's axis of (distance to each critical
                 structure - its margin) - the burr's or the shaft's radius
    score(d)   = min(c_shaft, c_crit, c_sat) - w_tilt phi(d)

so that the axis leans only as far as clearance needs (c_sat, the clearance beyond which nothing is
gained, ``[orientation] clearance_target``, 0.5 mm by default; w_tilt a small price on inclination:
a leaning tool moves the arm, and the arm is not in this score). The sequence of axes maximises

    sum_k score_k(d_k) - w_turn sum_k angle(d_k, d_{k+1})^2

over the candidates by dynamic programming (Viterbi), so that the axis does not jump between
equally good candidates. The chosen axes are then smoothed along the path (Gaussian, ``smoothing``
seconds), except at the keyframes where that blend would put the shaft into the bone (there, and beside,
the chosen axis stands), and interpolated by a cubic spline in time, so that R_d and omega_d are continuous.
Self-rotation follows the thesis's rule alpha = -theta (4.8): R_d = R_s Rx(pi) Rz(theta) Rx(phi)
Rz(-theta), the smallest rotation taking the access axis onto the tool axis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .distance_field import CavityFields
from .tool import Tool

__all__ = ["AxisSearch", "AxisProfile", "search_axes", "candidate_axes", "shaft_clearances", "shaft_terms", "axis_minimum"]


@dataclass(frozen=True)
class AxisSearch:
    """Settings of the search (module docstring); angles in rad, lengths in m, times in s."""

    max_inclination: float = np.pi / 6
    rings: int = 4
    per_ring: int = 8
    key_step: float = 0.1
    saturation: float = 0.0005
    tilt_weight: float = 0.001
    turn_weight: float = 0.005
    smoothing: float = 0.5
    shaft_points: int = 13


@dataclass(frozen=True, eq=False)
class AxisProfile:
    """The tool axis d(t) (local frame, unit, into the cavity) as a cubic spline over the keyframes."""

    spline: Any
    duration: float

    def axis(self, t: np.ndarray) -> np.ndarray:
        d = np.asarray(self.spline(np.clip(t, 0.0, self.duration)))
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def candidate_axes(settings: AxisSearch) -> tuple[np.ndarray, np.ndarray]:
    """Candidate axes (C, 3), local, into the cavity, and their inclinations phi (C,)."""
    axes, tilts = [np.array([0.0, 0.0, -1.0])], [0.0]
    for i in range(1, settings.rings + 1):
        phi = settings.max_inclination * i / settings.rings
        for beta in 2 * np.pi * (np.arange(settings.per_ring) + 0.5 * (i % 2)) / settings.per_ring:
            axes.append(np.array([np.sin(phi) * np.cos(beta), np.sin(phi) * np.sin(beta), -np.cos(phi)]))
            tilts.append(phi)
    return np.array(axes), np.array(tilts)


def shaft_clearances(
    fields: CavityFields, tool: Tool, centres: np.ndarray, axes: np.ndarray, points: int
) -> tuple[np.ndarray, np.ndarray]:
    """(c_shaft, c_crit) of burr centres (N, 3) with axes (N, 3) or (N, C, 3): shapes (N,) or (N, C).

    The minimum over the shaft's axis is found by :func:`axis_minimum` from ``points`` samples, refined to a
    quarter of the fields' voxel wherever the minimum may lie between them.
    """
    single = axes.ndim == 2
    ax = axes[:, None, :] if single else axes
    bone, crit_shaft = shaft_terms(fields, tool, centres, ax, points)
    crit_burr = fields.critical_clearance(centres) - tool.burr_radius
    crit = np.minimum(crit_shaft, crit_burr[:, None])
    return (bone[:, 0], crit[:, 0]) if single else (bone, crit)


def shaft_terms(
    fields: CavityFields, tool: Tool, centres: np.ndarray, axes: np.ndarray, points: int
) -> tuple[np.ndarray, np.ndarray]:
    """The shaft's own clearances (N, C), m, of burr centres (N, 3) with axes (N, C, 3): to the bone, and to each
    critical structure's margin (:func:`axis_minimum` over the shaft's axis, less the shaft's radius)."""
    n, c = axes.shape[:2]
    starts = np.repeat(np.asarray(centres, dtype=float), c, axis=0)
    dirs = axes.reshape(-1, 3)
    lo, hi = min(tool.burr_radius, tool.shaft_length), tool.shaft_length  # from the burr's surface
    res = fields.pitch / 4.0
    bone = axis_minimum(fields.bone_distance, starts, dirs, lo, hi, points, res).reshape(n, c) - tool.shaft_radius
    crit = axis_minimum(fields.critical_clearance, starts, dirs, lo, hi, points, res).reshape(n, c) - tool.shaft_radius
    return bone, crit


def axis_minimum(
    distance: Callable[[np.ndarray], np.ndarray],
    starts: np.ndarray,
    dirs: np.ndarray,
    lo: float,
    hi: float,
    points: int,
    resolution: float,
) -> np.ndarray:
    """min over lam in [lo, hi] (m) of ``distance(starts - lam dirs)`` for each of M segments (M, 3), shape (M,).

    Branch and bound on a 1-Lipschitz distance: ``points`` samples, then each interval [a, b] whose lower
    bound (d_a + d_b - |b - a|) / 2 is below the minimum found so far is halved, until it is no longer than
    ``resolution`` (m); the result is then within ``resolution / 2`` of the true minimum of the distance
    (a 2.4 mm sampling of a 30 mm shaft alone missed it by up to 1 mm where the shaft passes a rim edge).
    """
    m = len(starts)
    lam = np.linspace(lo, hi, max(points, 2))
    d = distance((starts[:, None, :] - lam[None, :, None] * dirs[:, None, :]).reshape(-1, 3)).reshape(m, -1)
    best = d.min(axis=1) if m else np.zeros(0)
    seg = np.repeat(np.arange(m), len(lam) - 1)
    a, b = np.tile(lam[:-1], m), np.tile(lam[1:], m)
    da, db = d[:, :-1].ravel(), d[:, 1:].ravel()
    while seg.size:
        live = (0.5 * (da + db - (b - a)) < best[seg]) & (b - a > resolution)
        seg, a, b, da, db = seg[live], a[live], b[live], da[live], db[live]
        if not seg.size:
            break
        mid = 0.5 * (a + b)
        dm = distance(starts[seg] - mid[:, None] * dirs[seg])
        np.minimum.at(best, seg, dm)
        seg, a, b = np.concatenate([seg, seg]), np.concatenate([a, mid]), np.concatenate([mid, b])
        da, db = np.concatenate([da, dm]), np.concatenate([dm, db])
    return best


def search_axes(
    fields: CavityFields,
    tool: Tool,
    position: Callable[[np.ndarray], np.ndarray],
    duration: float,
    settings: AxisSearch,
) -> AxisProfile:
    """The axis profile of a timed path (module docstring); ``position(t)`` gives local burr centres (N, 3)."""
    from scipy.interpolate import CubicSpline
    from scipy.ndimage import gaussian_filter1d

    keys = np.linspace(0.0, duration, max(int(np.ceil(duration / settings.key_step)), 1) + 1)
    centres = position(keys)
    cand, tilt = candidate_axes(settings)
    axes = np.broadcast_to(cand, (len(keys),) + cand.shape)
    c_shaft, c_crit = shaft_clearances(fields, tool, centres, axes, settings.shaft_points)
    score = np.minimum(np.minimum(c_shaft, c_crit), settings.saturation) - settings.tilt_weight * tilt[None, :]
    turn = np.arccos(np.clip(cand @ cand.T, -1.0, 1.0)) ** 2 * settings.turn_weight
    choice = _viterbi(score, turn)
    chosen = cand[choice]
    sigma = settings.smoothing / max(keys[1] - keys[0], 1e-12) if len(keys) > 1 else 0.0
    smooth = gaussian_filter1d(chosen, sigma, axis=0, mode="nearest") if sigma > 0.5 else chosen.copy()
    smooth /= np.linalg.norm(smooth, axis=1, keepdims=True)
    if sigma > 0.5:  # where smoothing blended the axes into the bone, the chosen ones stand (and at the keys beside)
        got = np.minimum(*shaft_clearances(fields, tool, centres, smooth, settings.shaft_points))
        had = np.minimum(c_shaft, c_crit)[np.arange(len(keys)), choice]
        bad = (got < 0.0) & (had > got)
        if bad.any():
            bad = np.convolve(bad, np.ones(3), mode="same") > 0
            smooth[bad] = chosen[bad]
    if len(keys) == 1:
        keys, smooth = np.array([0.0, max(duration, 1e-9)]), np.vstack([smooth, smooth])
    return AxisProfile(CubicSpline(keys, smooth, bc_type="clamped"), duration)


def _viterbi(score: np.ndarray, turn: np.ndarray) -> np.ndarray:
    """argmax over sequences of sum score[k, c_k] - sum turn[c_k, c_{k+1}] (K, C) -> (K,) indices."""
    K, C = score.shape
    best = score[0].copy()
    back = np.zeros((K, C), dtype=np.int64)
    for k in range(1, K):
        total = best[:, None] - turn  # from i to j
        back[k] = np.argmax(total, axis=0)
        best = total[back[k], np.arange(C)] + score[k]
    path = np.empty(K, dtype=np.int64)
    path[-1] = int(np.argmax(best))
    for k in range(K - 1, 0, -1):
        path[k - 1] = back[k, path[k]]
    return path
