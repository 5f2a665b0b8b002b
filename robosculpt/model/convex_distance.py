"""The distance between two convex shapes in compiled code: GJK on their support functions (numba).

The collision dampers of the constrained step need, per near pair, the distance and the witness points of a
link (cylinder, capsule, sphere, box) and an obstacle (the head's ellipsoid, the table's box) or another link.
coal computes them, but each call from Python costs microseconds; this is the same computation inside the
step's kernel. Gilbert, Johnson and Keerthi's algorithm (1988) on the Minkowski difference A - B: the support
point w = s_A(-v) - s_B(v) in the direction of the current closest point v, the simplex of such points reduced
to the face nearest the origin (Ericson, *Real-Time Collision Detection*, 2005, sections 5.1.2-5.1.6), until
the duality gap |v| - v.w / |v| (an upper less a lower bound of the distance) is below :data:`GAP` m, or an
iteration no longer moves v (:data:`PROGRESS`: where the support point jumps between a cylinder's rims, the gap
stays large while v has converged; the tests measure the distances against closed forms).

Spheres and capsules are a point and a segment inflated by their radius (as coal does): GJK runs on the cores,
which are polytopes (it then ends in finitely many steps), and the radii are subtracted. A pair whose cores
intersect (penetration) has no GJK distance: :func:`convex_distance` returns ``ok = False`` and the caller falls
back to coal's EPA. Shapes are given by their :data:`KINDS` code and ``size``: sphere (r), capsule and cylinder
(r, half-length along local z), box (half sides), ellipsoid (semi-axes); poses as world rotation and translation.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "KINDS",
    "GAP",
    "MAX_ITERATIONS",
    "EXACT",
    "BEYOND",
    "PENETRATING",
    "WORK_SIZE",
    "convex_distance",
    "convex_distance_into",
    "shape_code",
]

#: The shapes' codes (``kind``).
KINDS = {"sphere": 0, "capsule": 1, "cylinder": 2, "box": 3, "ellipsoid": 4}
#: GJK stops when its duality gap (m) is below this (or this times the distance, for distances above 1 m).
GAP = 1e-11
#: :func:`convex_distance`'s results: the distance found; proven beyond the bound asked; the cores intersect.
EXACT, BEYOND, PENETRATING = 0, 1, 2
#: GJK also stops when an iteration shrinks |v|^2 by less than this fraction (|v| by half of it).
PROGRESS = 1e-12
#: GJK's iterations at most (smooth pairs converge linearly; polytope cores in a few steps).
MAX_ITERATIONS = 200
#: The scratch :func:`convex_distance_into` takes (floats).
WORK_SIZE = 58
#: A tetrahedron's faces: three vertices, then the fourth (opposite) one.
_FACES = np.array([[0, 1, 2, 3], [0, 1, 3, 2], [0, 2, 3, 1], [1, 2, 3, 0]], dtype=np.int64)


@njit(cache=True, nogil=True, inline="always")
def _support_local(kind: int, size: np.ndarray, d0: float, d1: float, d2: float) -> tuple[float, float, float]:
    """The point of the shape's core (local frame) farthest along d: spheres and capsules without their radius."""
    if kind == 0:
        return 0.0, 0.0, 0.0
    if kind == 1:
        return 0.0, 0.0, size[1] if d2 >= 0.0 else -size[1]
    if kind == 2:
        r = np.sqrt(d0 * d0 + d1 * d1)
        z = size[1] if d2 >= 0.0 else -size[1]
        if r <= 0.0:
            return 0.0, 0.0, z
        return size[0] * d0 / r, size[0] * d1 / r, z
    if kind == 3:
        return (size[0] if d0 >= 0.0 else -size[0]), (size[1] if d1 >= 0.0 else -size[1]), (size[2] if d2 >= 0.0 else -size[2])
    a0, a1, a2 = size[0] * d0, size[1] * d1, size[2] * d2  # ellipsoid: A^2 d / |A d|
    r = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if r <= 0.0:
        return 0.0, 0.0, 0.0
    return size[0] * a0 / r, size[1] * a1 / r, size[2] * a2 / r


@njit(cache=True, nogil=True, inline="always")
def _support(kind: int, size: np.ndarray, R: np.ndarray, t: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
    """World support point of the core along world direction d: R s(R^T d) + t."""
    l0 = R[0, 0] * d[0] + R[1, 0] * d[1] + R[2, 0] * d[2]
    l1 = R[0, 1] * d[0] + R[1, 1] * d[1] + R[2, 1] * d[2]
    l2 = R[0, 2] * d[0] + R[1, 2] * d[1] + R[2, 2] * d[2]
    s0, s1, s2 = _support_local(kind, size, l0, l1, l2)
    for i in range(3):
        out[i] = R[i, 0] * s0 + R[i, 1] * s1 + R[i, 2] * s2 + t[i]


@njit(cache=True, nogil=True, inline="always")
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, nogil=True, inline="always")
def _dot_diff(u: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """u . (a - b)"""
    return u[0] * (a[0] - b[0]) + u[1] * (a[1] - b[1]) + u[2] * (a[2] - b[2])


@njit(cache=True, nogil=True, inline="always")
def _ddot(a: np.ndarray, b: np.ndarray, c: np.ndarray, e: np.ndarray) -> float:
    """(a - b) . (c - e)"""
    return (a[0] - b[0]) * (c[0] - e[0]) + (a[1] - b[1]) * (c[1] - e[1]) + (a[2] - b[2]) * (c[2] - e[2])


@njit(cache=True, nogil=True)
def _triangle(W: np.ndarray, ia: int, ib: int, ic: int, lam: np.ndarray) -> int:
    """Closest point to the origin on triangle (W[ia], W[ib], W[ic]) (Ericson 5.1.5) as barycentric weights in
    ``lam`` (over the three); returns the bit mask (1, 2, 4 for a, b, c) of the vertices it lies on."""
    a0, a1, a2 = W[ia, 0], W[ia, 1], W[ia, 2]  # scalars, not row views: a view costs a reference count
    ab0, ab1, ab2 = W[ib, 0] - a0, W[ib, 1] - a1, W[ib, 2] - a2
    ac0, ac1, ac2 = W[ic, 0] - a0, W[ic, 1] - a1, W[ic, 2] - a2
    d1, d2 = -(ab0 * a0 + ab1 * a1 + ab2 * a2), -(ac0 * a0 + ac1 * a1 + ac2 * a2)
    lam[0], lam[1], lam[2] = 0.0, 0.0, 0.0
    if d1 <= 0.0 and d2 <= 0.0:
        lam[0] = 1.0
        return 1
    b0, b1, b2 = W[ib, 0], W[ib, 1], W[ib, 2]
    d3, d4 = -(ab0 * b0 + ab1 * b1 + ab2 * b2), -(ac0 * b0 + ac1 * b1 + ac2 * b2)
    if d3 >= 0.0 and d4 <= d3:
        lam[1] = 1.0
        return 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        lam[0], lam[1] = 1.0 - v, v
        return 3
    c0, c1, c2 = W[ic, 0], W[ic, 1], W[ic, 2]
    d5, d6 = -(ab0 * c0 + ab1 * c1 + ab2 * c2), -(ac0 * c0 + ac1 * c1 + ac2 * c2)
    if d6 >= 0.0 and d5 <= d6:
        lam[2] = 1.0
        return 4
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        lam[0], lam[2] = 1.0 - w, w
        return 5
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        lam[1], lam[2] = 1.0 - w, w
        return 6
    den = va + vb + vc
    if den == 0.0:  # a degenerate triangle: its first vertex
        lam[0] = 1.0
        return 1
    v, w = vb / den, vc / den
    lam[0], lam[1], lam[2] = 1.0 - v - w, v, w
    return 7


@njit(cache=True, nogil=True, inline="always")
def _copy_vertex(W: np.ndarray, A: np.ndarray, B: np.ndarray, src: int, dst: int) -> None:
    for i in range(3):
        W[dst, i], A[dst, i], B[dst, i] = W[src, i], A[src, i], B[src, i]


@njit(cache=True, nogil=True)
def _reduce(W: np.ndarray, A: np.ndarray, B: np.ndarray, n: int, lam: np.ndarray, work: np.ndarray) -> int:
    """Replace the simplex W[:n] (with its support points A, B) by the face nearest the origin and its weights
    ``lam``; returns its size, or 4 when the origin is inside the tetrahedron (the cores intersect)."""
    if n == 1:
        lam[0] = 1.0
        return 1
    if n == 2:
        e0, e1, e2 = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
        den = e0 * e0 + e1 * e1 + e2 * e2
        t = 0.0 if den <= 0.0 else min(max(-(e0 * W[0, 0] + e1 * W[0, 1] + e2 * W[0, 2]) / den, 0.0), 1.0)
        if t >= 1.0:
            _copy_vertex(W, A, B, 1, 0)
        if t <= 0.0 or t >= 1.0:
            lam[0] = 1.0
            return 1
        lam[0], lam[1] = 1.0 - t, t
        return 2
    tri, weights = work[0:3], work[3:6]  # two views a call (reference counts), not one per face
    best, best_mask, best_face = np.inf, 0, 0
    inside = n == 4
    for f in range(1 if n == 3 else 4):
        ia, ib, ic, io = _FACES[f, 0], _FACES[f, 1], _FACES[f, 2], _FACES[f, 3]
        if n == 4:  # is the origin on the far side of this face from the fourth vertex?
            u0, u1, u2 = W[ib, 0] - W[ia, 0], W[ib, 1] - W[ia, 1], W[ib, 2] - W[ia, 2]
            v0, v1, v2 = W[ic, 0] - W[ia, 0], W[ic, 1] - W[ia, 1], W[ic, 2] - W[ia, 2]
            n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0
            side_origin = -(n0 * W[ia, 0] + n1 * W[ia, 1] + n2 * W[ia, 2])
            side_other = n0 * (W[io, 0] - W[ia, 0]) + n1 * (W[io, 1] - W[ia, 1]) + n2 * (W[io, 2] - W[ia, 2])
            if side_origin * side_other <= 0.0:
                inside = False  # the origin is beyond this face (or on it); every face is measured all the same:
            # a sign test on a nearly flat tetrahedron is not to be trusted with skipping the nearest face
        mask = _triangle(W, ia, ib, ic, tri)
        p0 = tri[0] * W[ia, 0] + tri[1] * W[ib, 0] + tri[2] * W[ic, 0]
        p1 = tri[0] * W[ia, 1] + tri[1] * W[ib, 1] + tri[2] * W[ic, 1]
        p2 = tri[0] * W[ia, 2] + tri[1] * W[ib, 2] + tri[2] * W[ic, 2]
        dist = p0 * p0 + p1 * p1 + p2 * p2
        if dist < best:
            best, best_mask, best_face = dist, mask, f
            weights[0], weights[1], weights[2] = tri[0], tri[1], tri[2]
    if inside:
        return 4
    m = 0
    for s in range(3):  # vertices in increasing index order: copying down never overwrites one still to be read
        if best_mask & (1 << s):
            src = _FACES[best_face, s]
            if src != m:
                _copy_vertex(W, A, B, src, m)
            lam[m] = weights[s]
            m += 1
    return m


@njit(cache=True, nogil=True)
def convex_distance_into(
    kind_a: int,
    size_a: np.ndarray,
    R_a: np.ndarray,
    t_a: np.ndarray,
    kind_b: int,
    size_b: np.ndarray,
    R_b: np.ndarray,
    t_b: np.ndarray,
    out: np.ndarray,
    guess: np.ndarray,
    beyond: float,
    work: np.ndarray,
) -> int:
    """The distance of shapes a and b (module docstring) into ``out``: (d, p_a (3), p_b (3), normal from a to b (3)),
    world frame, m.

    ``guess`` (3,): the first direction (the last p_a - p_b of a pair measured before: GJK then starts next to the
    answer; zero: the centres' difference), overwritten with this one's. Returns :data:`EXACT`; :data:`BEYOND` when
    the distance is proven above ``beyond`` (m) before it is found (``out[0]`` then holds that lower bound, the rest
    untouched: a pair beyond a damper's influence needs no more); :data:`PENETRATING` (``out`` untouched) when the
    cores intersect (not this algorithm's). ``work``: :data:`WORK_SIZE` floats of scratch (compiled callers keep one)."""
    W, A, B = work[0:12].reshape((4, 3)), work[12:24].reshape((4, 3)), work[24:36].reshape((4, 3))
    lam, scratch = work[36:40], work[40:46]
    v, nv, sa, sb = work[46:49], work[49:52], work[52:55], work[55:58]
    lam[:] = 0.0
    ra = size_a[0] if kind_a <= 1 else 0.0  # the inflated shapes' radii
    rb = size_b[0] if kind_b <= 1 else 0.0
    for i in range(3):
        v[i] = guess[i]
    if _dot(v, v) <= 0.0:
        for i in range(3):  # a first direction: between the centres
            v[i] = t_a[i] - t_b[i]
        if _dot(v, v) <= 0.0:
            v[0] = 1.0
    n = 0
    for _ in range(MAX_ITERATIONS):
        for i in range(3):
            nv[i] = -v[i]
        _support(kind_a, size_a, R_a, t_a, nv, sa)
        _support(kind_b, size_b, R_b, t_b, v, sb)
        vv = _dot(v, v)
        norm = np.sqrt(vv)
        lower = _dot_diff(v, sa, sb) / norm
        if lower - ra - rb > beyond:
            out[0] = lower - ra - rb
            for i in range(3):
                guess[i] = v[i]
            return BEYOND
        if n > 0 and norm - lower <= GAP * max(1.0, norm):
            break  # the duality gap: |v| bounds the distance from above, v.w / |v| from below
        duplicate = False
        for s in range(n):
            if W[s, 0] == sa[0] - sb[0] and W[s, 1] == sa[1] - sb[1] and W[s, 2] == sa[2] - sb[2]:
                duplicate = True
        if duplicate:
            break  # no progress in floating point
        for i in range(3):
            W[n, i], A[n, i], B[n, i] = sa[i] - sb[i], sa[i], sb[i]
        started = n > 0  # v is a point of the simplex (the first v is only a direction)
        n = _reduce(W, A, B, n + 1, lam, scratch)
        if n == 4:
            return PENETRATING
        for i in range(3):
            v[i] = lam[0] * W[0, i] + (lam[1] * W[1, i] if n > 1 else 0.0) + (lam[2] * W[2, i] if n > 2 else 0.0)
        vv_new = _dot(v, v)
        if vv_new <= 1e-28:
            return PENETRATING  # the origin on the simplex: touching or intersecting cores
        if started and vv - vv_new <= PROGRESS * vv:
            break  # no progress: a support point far from v moves it by next to nothing (a cylinder's rims)
    pa, pb = sa, sb  # reused: the witness points on the cores
    for i in range(3):
        pa[i], pb[i] = 0.0, 0.0
        for s in range(n):
            pa[i] += lam[s] * A[s, i]
            pb[i] += lam[s] * B[s, i]
    core = np.sqrt(_ddot(pb, pa, pb, pa))
    if core <= 0.0:
        return PENETRATING
    out[0] = core - ra - rb
    for i in range(3):
        nrm = (pb[i] - pa[i]) / core
        out[1 + i] = pa[i] + ra * nrm
        out[4 + i] = pb[i] - rb * nrm
        out[7 + i] = nrm
        guess[i] = pa[i] - pb[i]
    return EXACT


@njit(cache=True, nogil=True)
def convex_distance(
    kind_a: int,
    size_a: np.ndarray,
    R_a: np.ndarray,
    t_a: np.ndarray,
    kind_b: int,
    size_b: np.ndarray,
    R_b: np.ndarray,
    t_b: np.ndarray,
    out: np.ndarray,
    guess: np.ndarray,
    beyond: float = np.inf,
) -> int:
    """:func:`convex_distance_into` with its own scratch (a call from Python)."""
    return convex_distance_into(kind_a, size_a, R_a, t_a, kind_b, size_b, R_b, t_b, out, guess, beyond, np.empty(WORK_SIZE))


def shape_code(geometry: object) -> tuple[int, np.ndarray] | None:
    """The :data:`KINDS` code and ``size`` of a coal shape (module docstring), or None for one GJK here does not
    take (a mesh, a cone, a plane: coal measures those)."""
    import coal

    size = np.zeros(3)
    if isinstance(geometry, coal.Sphere):
        size[0] = geometry.radius
        return KINDS["sphere"], size
    if isinstance(geometry, coal.Capsule | coal.Cylinder):
        size[0], size[1] = geometry.radius, geometry.halfLength
        return KINDS["capsule" if isinstance(geometry, coal.Capsule) else "cylinder"], size
    if isinstance(geometry, coal.Box):
        return KINDS["box"], np.asarray(geometry.halfSide, dtype=float).copy()
    if isinstance(geometry, coal.Ellipsoid):
        return KINDS["ellipsoid"], np.asarray(geometry.radii, dtype=float).copy()
    return None
