"""numba kernels of the path: its keypoints, and the shaft's capsule tested against the bone's columns.

:func:`shaft_sweep` compiles in :func:`robosculpt.analysis.cut._columns.merge` and ``capsule_z``; numba's disk cache
keys on this file only, so after changing those, clear ``__pycache__/_shaft.*.nb[ci]`` (a stale kernel reads the
removed intervals in their old layout).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._columns import capsule_z, merge


@njit(cache=True, nogil=True)
def _deviation(points: np.ndarray, a: int, e: int) -> float:
    """The farthest of points a+1 .. e-1 from the chord a-e (m)."""
    p0, p1 = points[a], points[e]
    d0, d1, d2 = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    L2 = d0 * d0 + d1 * d1 + d2 * d2
    worst = 0.0
    for k in range(a + 1, e):
        w0, w1, w2 = points[k, 0] - p0[0], points[k, 1] - p0[1], points[k, 2] - p0[2]
        s = (w0 * d0 + w1 * d1 + w2 * d2) / L2 if L2 > 0.0 else 0.0
        s = min(max(s, 0.0), 1.0)
        e0, e1, e2 = w0 - s * d0, w1 - s * d1, w2 - s * d2
        worst = max(worst, e0 * e0 + e1 * e1 + e2 * e2)
    return math.sqrt(worst)


@njit(cache=True, nogil=True)
def keypoints(points: np.ndarray, tol: float) -> np.ndarray:
    """Indices of a polyline through ``points`` (n, 3) whose chords stay within ``tol`` (m) of the samples between
    (first and last kept; each chord grown exponentially, then bisected)."""
    n = points.shape[0]
    keep = np.empty(n, dtype=np.int64)
    m = 0
    a = 0
    keep[m] = 0
    m += 1
    while a < n - 1:
        good, step = a + 1, 1
        while True:  # grow
            e = min(a + 2 * step, n - 1)
            if _deviation(points, a, e) > tol:
                bad = e
                break
            good = e
            if e == n - 1:
                bad = -1
                break
            step *= 2
        if bad > 0:
            while bad - good > 1:  # bisect
                mid = (good + bad) // 2
                if _deviation(points, a, mid) > tol:
                    bad = mid
                else:
                    good = mid
        keep[m] = good
        m += 1
        a = good
    return keep[:m]


@njit(cache=True, nogil=True, inline="always")
def _segment_distance(px: float, py: float, pz: float, s0: np.ndarray, s1: np.ndarray) -> float:
    d0, d1, d2 = s1[0] - s0[0], s1[1] - s0[1], s1[2] - s0[2]
    L2 = d0 * d0 + d1 * d1 + d2 * d2
    w0, w1, w2 = px - s0[0], py - s0[1], pz - s0[2]
    s = (w0 * d0 + w1 * d1 + w2 * d2) / L2 if L2 > 0.0 else 0.0
    s = min(max(s, 0.0), 1.0)
    e0, e1, e2 = w0 - s * d0, w1 - s * d1, w2 - s * d2
    return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)


@njit(cache=True, nogil=True)
def shaft_sweep(
    centres: np.ndarray,
    axes: np.ndarray,
    t: np.ndarray,
    check: np.ndarray,
    burr_radius: float,
    shaft_radius: float,
    shaft_length: float,
    skull: np.ndarray,
    zcap: float,
    x0: float,
    y0: float,
    h: float,
    nx: int,
    ny: int,
    start: np.ndarray,
    z: np.ndarray,
    store: np.ndarray,
    count: np.ndarray,
    overflow: np.ndarray,
) -> tuple[float, float, float, np.ndarray]:
    """The shaft's capsule (radius ``shaft_radius`` over lambda in [burr_radius, shaft_length] along -axis from each
    centre) against the bone (below the skull, outside the cavity's crossings), between samples i-1 and i for every
    i with ``check[i]``, sub-stepped so that no point of the shaft moves more than h/2.

    Returns:
        (deepest reach into the bone (m, 0 when never), its time, the first time (inf: never), its point (3,)); the
        bone inside the capsules is merged into ``store``/``count``.
    """
    n = centres.shape[0]
    deepest, when, first = 0.0, math.inf, math.inf
    where = np.full(3, np.nan)
    s0 = np.empty(3)
    s1 = np.empty(3)
    c = np.empty(3)
    a = np.empty(3)
    lam0 = min(burr_radius, shaft_length)
    for i in range(n):
        if not check[i]:
            continue
        prev = max(i - 1, 0)
        move = 0.0
        for d in range(3):
            move += (centres[i, d] - centres[prev, d]) ** 2
        turn = 0.0
        for d in range(3):
            turn += (axes[i, d] - axes[prev, d]) ** 2
        steps = max(int(math.ceil((math.sqrt(move) + shaft_length * math.sqrt(turn)) / (0.5 * h))), 1)
        for sub in range(1, steps + 1):
            f = sub / steps
            norm = 0.0
            for d in range(3):
                c[d] = centres[prev, d] + f * (centres[i, d] - centres[prev, d])
                a[d] = axes[prev, d] + f * (axes[i, d] - axes[prev, d])
                norm += a[d] * a[d]
            norm = math.sqrt(norm)
            for d in range(3):
                a[d] /= norm
                s0[d] = c[d] - lam0 * a[d]
                s1[d] = c[d] - shaft_length * a[d]
            # only the part of the shaft below the highest skull over the lattice (+ its radius) can touch bone
            ztop = zcap + shaft_radius
            if s0[2] > ztop and s1[2] > ztop:
                continue
            if s1[2] > ztop:
                g = (ztop - s0[2]) / (s1[2] - s0[2])
                for d in range(3):
                    s1[d] = s0[d] + g * (s1[d] - s0[d])
            elif s0[2] > ztop:
                g = (ztop - s1[2]) / (s0[2] - s1[2])
                for d in range(3):
                    s0[d] = s1[d] + g * (s0[d] - s1[d])
            i0 = max(int(math.ceil((min(s0[0], s1[0]) - shaft_radius - x0) / h)), 0)
            i1 = min(int(math.floor((max(s0[0], s1[0]) + shaft_radius - x0) / h)), nx - 1)
            j0 = max(int(math.ceil((min(s0[1], s1[1]) - shaft_radius - y0) / h)), 0)
            j1 = min(int(math.floor((max(s0[1], s1[1]) + shaft_radius - y0) / h)), ny - 1)
            # the unconstrained nearest height on a column: over the segment's point nearest in x-y
            q0, q1 = s1[0] - s0[0], s1[1] - s0[1]
            qq = q0 * q0 + q1 * q1
            for ii in range(i0, i1 + 1):
                x = x0 + ii * h
                for jj in range(j0, j1 + 1):
                    y = y0 + jj * h
                    lo, hi = capsule_z(x, y, s0, s1, shaft_radius)
                    hi = min(hi, skull[0] * x + skull[1] * y + skull[2])
                    if lo >= hi:
                        continue
                    col = ii * ny + jj
                    u = ((x - s0[0]) * q0 + (y - s0[1]) * q1) / qq if qq > 0.0 else 0.0
                    u = min(max(u, 0.0), 1.0)
                    zstar = s0[2] + u * (s1[2] - s0[2])
                    below = -math.inf
                    e = start[col]
                    while True:  # the bone's pieces: the gaps between the cavity's intervals
                        above = z[e] if e < start[col + 1] - 1 else math.inf
                        plo, phi = max(lo, below), min(hi, above)
                        if plo < phi:
                            merge(store, count, col, plo, phi, overflow)
                            zc = min(max(zstar, plo), phi)
                            depth = shaft_radius - _segment_distance(x, y, zc, s0, s1)
                            tt = t[prev] + f * (t[i] - t[prev])
                            if tt < first:
                                first = tt
                            if depth > deepest:
                                deepest, when = depth, tt
                                where[0], where[1], where[2] = x, y, zc
                        if above == math.inf or above >= hi:
                            break
                        below = z[e + 1]
                        e += 2
    return deepest, when, first, where


@njit(cache=True, nogil=True)
def shaft_near(
    centres: np.ndarray,
    axes: np.ndarray,
    lam0: float,
    lam1: float,
    reach: float,
    dist: np.ndarray,
    origin: np.ndarray,
    pitch: float,
) -> np.ndarray:
    """Whether each pose's shaft axis (centre - lambda axis, lambda in [lam0, lam1], sampled at ``pitch``) comes within
    ``reach`` of the bone by the grid's distance ``dist`` (nearest voxel; beside or below the grid: bone, above: air)."""
    n = centres.shape[0]
    nx, ny, nz = dist.shape
    out = np.zeros(n, dtype=np.bool_)
    ztop = origin[2] + pitch * (nz - 1)
    steps = max(int(math.ceil((lam1 - lam0) / pitch)), 1)
    for q in range(n):
        for s in range(steps + 1):
            lam = lam0 + (lam1 - lam0) * s / steps
            x = centres[q, 0] - lam * axes[q, 0]
            y = centres[q, 1] - lam * axes[q, 1]
            zz = centres[q, 2] - lam * axes[q, 2]
            if zz > ztop:
                if axes[q, 2] < 0.0:
                    break  # the rest of the shaft is higher still
                continue
            i = int(round((x - origin[0]) / pitch))
            j = int(round((y - origin[1]) / pitch))
            k = int(round((zz - origin[2]) / pitch))
            if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny:
                out[q] = True
                break
            if dist[i, j, min(k, nz - 1)] <= reach:
                out[q] = True
                break
    return out
