"""Signed distances from the robot's convex collision shapes to a non-convex obstacle given as a distance field.

A :class:`DistanceField` holds the obstacle's signed distance phi (m; + outside, - inside) at the nodes
``origin + pitch * (i, j, k)`` of a world-axis-aligned grid, read by trilinear interpolation; its gradient
(the interpolant's) is the outward normal. A point beyond the grid gets ``phi(clamped) + |p - clamped|``.

The distance of a robot shape (in its own frame, z the axis of a cylinder or capsule) to the obstacle is
the smallest phi over the shape, found along the shape's axis:

* sphere (radius r): ``phi(c) - r``;
* capsule (r, half-length L): ``min_s phi(c + s a) - r`` over s in [-L, L];
* cylinder (r, L): ``min_s phi(x_s + r u_s)``, x_s = c + s a and u_s the unit vector of the disc at x_s
  against the gradient's part square to the axis (its point nearest the obstacle to first order, the rim);
  the caps are the discs at s = +-L;
* box (half sides): the smallest phi over its corners and points along its edges at most
  :data:`SEARCH_STEP` apart.

The axis is sampled every :data:`SEARCH_STEP` at most, then the best sample's bracket is narrowed by
golden sections (:data:`GOLDEN_ROUNDS`), phi read at each rim point: the minimum is exact but for the
field's own error when phi
along the axis is unimodal over one sample interval (a head's curvature radius is centimetres, the
interval 8 mm). The witness points are the shape's point p1 at the minimum and its foot on the surface
``p2 = p1 - phi n`` (n the unit gradient, by central differences a pitch apart), and the normal from shape to
obstacle is ``-n``: the rows of the constrained IK's dampers work unchanged inside the obstacle, where the distance
is negative (minus the depth of the shape's deepest point: at most coal's penetration depth, the translation that
separates the two).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from .convex_distance import KINDS

__all__ = ["DistanceField", "SHAPE_KINDS", "SEARCH_STEP", "GOLDEN_ROUNDS", "shape_distances", "distances_into"]

#: Codes of the robot shapes the field measures (the ``kind`` column of :func:`shape_distances`): GJK's codes.
SHAPE_KINDS = {name: KINDS[name] for name in ("sphere", "capsule", "cylinder", "box")}
#: Largest spacing (m) of the samples along a shape's axis (and a box's edges) before the golden-section refinement.
SEARCH_STEP = 8e-3
#: Golden-section rounds on the best sample's bracket: it shrinks by 0.618^12 = 3.2e-3 (51 um of a 16 mm bracket).
GOLDEN_ROUNDS = 12
_GOLD = 0.6180339887498949


@dataclass(frozen=True, eq=False)
class DistanceField:
    """An obstacle's signed distance (m) on a grid: node (i, j, k) at ``origin + pitch * (i, j, k)`` (world, m).

    Attributes:
        origin: the first node (3,), m; pitch: the node spacing, m; values: phi at the nodes (nx, ny, nz), m.
        error_bound: the stated bound (m) of |phi - the exact distance to the surface| where it is used (its builder's).
    """

    origin: np.ndarray
    pitch: float
    values: np.ndarray
    error_bound: float = float("nan")
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def placed(self, rotation: np.ndarray, translation: np.ndarray) -> DistanceField:
        """The same field with its grid's frame at ``translation`` (3,), ``rotation`` (3, 3) in the world: the grid is
        computed once in the obstacle's own frame and moves with it."""
        R = np.ascontiguousarray(rotation, dtype=float)
        return replace(self, rotation=R, translation=np.ascontiguousarray(translation, dtype=float))

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", np.ascontiguousarray(self.origin, dtype=float))
        object.__setattr__(self, "pitch", float(self.pitch))
        object.__setattr__(self, "values", np.ascontiguousarray(self.values, dtype=float))

    def _local(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.ascontiguousarray((p - self.translation) @ self.rotation)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """phi (m) at world points (..., 3)."""
        p = self._local(points)
        out, grad = np.empty(len(p)), np.empty((len(p), 3))
        _points(self.values, self.origin, float(self.pitch), p, out, grad)
        return out.reshape(np.shape(points)[:-1])

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """The interpolant's gradient at world points (..., 3), in world axes."""
        p = self._local(points)
        out, grad = np.empty(len(p)), np.empty((len(p), 3))
        _points(self.values, self.origin, float(self.pitch), p, out, grad)
        return (grad @ self.rotation.T).reshape(np.shape(points))


@njit(cache=True, nogil=True, inline="always")
def _clamp(q: float, lo: float, hi: float) -> tuple[float, float]:
    if q < lo:
        return lo, q - lo
    if q > hi:
        return hi, q - hi
    return q, 0.0


@njit(cache=True, nogil=True)
def _phi(v: np.ndarray, o: np.ndarray, h: float, x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """(phi, its gradient) at (x, y, z) by trilinear interpolation (beyond the grid: clamped plus the gap)."""
    n0, n1, n2 = v.shape
    cx, gx = _clamp(x, o[0], o[0] + h * (n0 - 1))
    cy, gy = _clamp(y, o[1], o[1] + h * (n1 - 1))
    cz, gz = _clamp(z, o[2], o[2] + h * (n2 - 1))
    fx, fy, fz = (cx - o[0]) / h, (cy - o[1]) / h, (cz - o[2]) / h
    i, j, k = min(int(fx), n0 - 2), min(int(fy), n1 - 2), min(int(fz), n2 - 2)
    tx, ty, tz = fx - i, fy - j, fz - k
    c000, c100, c010, c110 = v[i, j, k], v[i + 1, j, k], v[i, j + 1, k], v[i + 1, j + 1, k]
    c001, c101, c011, c111 = v[i, j, k + 1], v[i + 1, j, k + 1], v[i, j + 1, k + 1], v[i + 1, j + 1, k + 1]
    c00 = c000 + tx * (c100 - c000)
    c10 = c010 + tx * (c110 - c010)
    c01 = c001 + tx * (c101 - c001)
    c11 = c011 + tx * (c111 - c011)
    c0 = c00 + ty * (c10 - c00)
    c1 = c01 + ty * (c11 - c01)
    val = c0 + tz * (c1 - c0)
    dx0 = (c100 - c000) + ty * ((c110 - c010) - (c100 - c000))
    dx1 = (c101 - c001) + ty * ((c111 - c011) - (c101 - c001))
    dgx = (dx0 + tz * (dx1 - dx0)) / h
    dgy = ((c10 - c00) + tz * ((c11 - c01) - (c10 - c00))) / h
    dgz = (c1 - c0) / h
    out = np.sqrt(gx * gx + gy * gy + gz * gz)
    if out > 0.0:
        return val + out, gx / out, gy / out, gz / out
    return val, dgx, dgy, dgz


@njit(cache=True, nogil=True)
def _normal(v: np.ndarray, o: np.ndarray, h: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """phi's gradient by central differences of the interpolant a pitch apart: smooth across the cells (the
    interpolant's own gradient jumps from cell to cell, by O(h) of the curvature), O(h^2) for a smooth phi."""
    gx = _phi(v, o, h, x + h, y, z)[0] - _phi(v, o, h, x - h, y, z)[0]
    gy = _phi(v, o, h, x, y + h, z)[0] - _phi(v, o, h, x, y - h, z)[0]
    gz = _phi(v, o, h, x, y, z + h)[0] - _phi(v, o, h, x, y, z - h)[0]
    return gx / (2.0 * h), gy / (2.0 * h), gz / (2.0 * h)


@njit(cache=True, nogil=True)
def _points(v: np.ndarray, o: np.ndarray, h: float, p: np.ndarray, out: np.ndarray, grad: np.ndarray) -> None:
    for m in range(p.shape[0]):
        out[m], grad[m, 0], grad[m, 1], grad[m, 2] = _phi(v, o, h, p[m, 0], p[m, 1], p[m, 2])


@njit(cache=True, nogil=True)
def _on_axis(
    v: np.ndarray, o: np.ndarray, h: float, c: np.ndarray, a: np.ndarray, s: float, r: float, rim: bool
) -> tuple[float, float, float, float]:
    """(phi, point) at the axis point c + s a (phi less r for a capsule), or at the disc's rim point nearest the
    obstacle to first order (rim: phi read at that point, never extrapolated: the interpolant's gradient jumps
    from cell to cell, and ``phi - r |grad_perp|`` with it, by 0.1 mm, enough to pick the wrong end of a link)."""
    x, y, z = c[0] + s * a[0], c[1] + s * a[1], c[2] + s * a[2]
    val, g0, g1, g2 = _phi(v, o, h, x, y, z)
    if not rim:
        return val - r, x, y, z
    ga = g0 * a[0] + g1 * a[1] + g2 * a[2]
    u0, u1, u2 = g0 - ga * a[0], g1 - ga * a[1], g2 - ga * a[2]
    nu = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if nu < 1e-12:
        return val, x, y, z
    x, y, z = x - r * u0 / nu, y - r * u1 / nu, z - r * u2 / nu
    return _phi(v, o, h, x, y, z)[0], x, y, z


@njit(cache=True, nogil=True)
def _segment(
    v: np.ndarray, o: np.ndarray, h: float, c: np.ndarray, a: np.ndarray, half: float, r: float, rim: bool
) -> tuple[float, float, float, float]:
    """min over s in [-half, half] of :func:`_on_axis`: (the value, the shape's point there)."""
    n = max(2, int(np.ceil(2.0 * half / SEARCH_STEP)))
    step = 2.0 * half / n
    fbest, jbest = np.inf, 0
    for j in range(n + 1):
        f = _on_axis(v, o, h, c, a, -half + j * step, r, rim)[0]
        if f < fbest:
            fbest, jbest = f, j
    lo = -half + max(jbest - 1, 0) * step
    hi = -half + min(jbest + 1, n) * step
    s1, s2 = hi - _GOLD * (hi - lo), lo + _GOLD * (hi - lo)
    f1 = _on_axis(v, o, h, c, a, s1, r, rim)[0]
    f2 = _on_axis(v, o, h, c, a, s2, r, rim)[0]
    for _ in range(GOLDEN_ROUNDS):
        if f1 < f2:
            hi, s2, f2 = s2, s1, f1
            s1 = hi - _GOLD * (hi - lo)
            f1 = _on_axis(v, o, h, c, a, s1, r, rim)[0]
        else:
            lo, s1, f1 = s1, s2, f2
            s2 = lo + _GOLD * (hi - lo)
            f2 = _on_axis(v, o, h, c, a, s2, r, rim)[0]
    s_best = -half + jbest * step
    if f1 < fbest:
        fbest, s_best = f1, s1
    if f2 < fbest:
        fbest, s_best = f2, s2
    return _on_axis(v, o, h, c, a, s_best, r, rim)


@njit(cache=True, nogil=True)
def _box(
    v: np.ndarray, o: np.ndarray, h: float, R: np.ndarray, t: np.ndarray, half: np.ndarray
) -> tuple[float, float, float, float]:
    fbest, bx, by, bz = np.inf, t[0], t[1], t[2]
    loc = np.empty(3)
    for axis in range(3):
        n = max(1, int(np.ceil(2.0 * half[axis] / SEARCH_STEP)))
        for corner in range(4):
            b = 0
            for d in range(3):
                if d != axis:
                    loc[d] = half[d] if (corner >> b) & 1 else -half[d]
                    b += 1
            for j in range(n + 1):
                loc[axis] = -half[axis] + 2.0 * half[axis] * j / n
                x = t[0] + R[0, 0] * loc[0] + R[0, 1] * loc[1] + R[0, 2] * loc[2]
                y = t[1] + R[1, 0] * loc[0] + R[1, 1] * loc[1] + R[1, 2] * loc[2]
                z = t[2] + R[2, 0] * loc[0] + R[2, 1] * loc[1] + R[2, 2] * loc[2]
                f = _phi(v, o, h, x, y, z)[0]
                if f < fbest:
                    fbest, bx, by, bz = f, x, y, z
    return fbest, bx, by, bz


@njit(cache=True, nogil=True)
def distances_into(
    v: np.ndarray,
    o: np.ndarray,
    h: float,
    Rf: np.ndarray,
    tf: np.ndarray,
    kind: np.ndarray,
    size: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    d: np.ndarray,
    p1: np.ndarray,
    p2: np.ndarray,
    normal: np.ndarray,
) -> None:
    """:func:`shape_distances` into the caller's arrays, from the field's own (``v`` its values, ``o`` origin, ``h``
    pitch, ``Rf``/``tf`` its placement): what compiled code calls (the constrained step's narrow phase)."""
    a = np.empty(3)
    c = np.empty(3)
    Rl = np.empty((3, 3))
    for m in range(kind.shape[0]):
        for i in range(3):  # the shape's pose in the field's frame: Rf^T R, Rf^T (t - tf)
            c[i] = Rf[0, i] * (t[m, 0] - tf[0]) + Rf[1, i] * (t[m, 1] - tf[1]) + Rf[2, i] * (t[m, 2] - tf[2])
            for j in range(3):
                Rl[i, j] = Rf[0, i] * R[m, 0, j] + Rf[1, i] * R[m, 1, j] + Rf[2, i] * R[m, 2, j]
        a[0], a[1], a[2] = Rl[0, 2], Rl[1, 2], Rl[2, 2]
        r = size[m, 0]
        if kind[m] == 0 or kind[m] == 1:  # a sphere: a capsule of no length
            half = size[m, 1] if kind[m] == 1 else 0.0
            bx, by, bz = _segment(v, o, h, c, a, half, 0.0, False)[1:]
            _, g0, g1, g2 = _phi(v, o, h, bx, by, bz)
            ng = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
            if ng > 1e-12:
                bx, by, bz = bx - r * g0 / ng, by - r * g1 / ng, bz - r * g2 / ng
        elif kind[m] == 2:
            bx, by, bz = _segment(v, o, h, c, a, size[m, 1], r, True)[1:]
        else:
            bx, by, bz = _box(v, o, h, Rl, c, size[m])[1:]
        phi = _phi(v, o, h, bx, by, bz)[0]
        g0, g1, g2 = _normal(v, o, h, bx, by, bz)
        ng = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        n0, n1, n2 = (g0 / ng, g1 / ng, g2 / ng) if ng > 1e-12 else (0.0, 0.0, 0.0)
        d[m] = phi
        q0, q1, q2 = bx - phi * n0, by - phi * n1, bz - phi * n2
        for i in range(3):  # back to the world
            p1[m, i] = tf[i] + Rf[i, 0] * bx + Rf[i, 1] * by + Rf[i, 2] * bz
            p2[m, i] = tf[i] + Rf[i, 0] * q0 + Rf[i, 1] * q1 + Rf[i, 2] * q2
            normal[m, i] = -(Rf[i, 0] * n0 + Rf[i, 1] * n1 + Rf[i, 2] * n2)


def shape_distances(
    distance_field: DistanceField, kind: np.ndarray, size: np.ndarray, R: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distances (m) of M robot shapes to the field's obstacle (module docstring).

    Args:
        distance_field: the obstacle.
        kind: (M,) int64 codes of :data:`SHAPE_KINDS`; size: (M, 3): sphere (r, -, -), capsule and cylinder (r, L, -)
            with L the half-length, box (the half sides); R, t: (M, 3, 3), (M, 3) the shapes' world poses. All
            C-contiguous float64 (int64 for kind): the caller's arrays are passed as they are (a step's hot path).

    Returns:
        (d (M,), p1 (M, 3) on the shape, p2 (M, 3) on the surface, normal (M, 3) from shape to obstacle).
    """
    m = len(kind)
    d, p1, p2, normal = np.empty(m), np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    f = distance_field
    distances_into(f.values, f.origin, f.pitch, f.rotation, f.translation, kind, size, R, t, d, p1, p2, normal)
    return d, p1, p2, normal
