"""Exact point-to-mesh distances (numba): a bounding-box tree over the triangles, searched nearest box first.

A query farther than ``reach`` from every triangle gets +inf. The sign (+ inside a closed mesh with outward normals)
is the nearest triangle's side, the tie between triangles sharing the nearest edge or vertex broken by the one that
faces the point most squarely (the angle between its normal and the point's offset the smallest).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["MeshDistance"]


#: Most triangles of a leaf of the bounding-volume tree.
_LEAF = 4


@njit(cache=True, nogil=True)
def _build(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A bounding-box tree over the triangles (median splits on the centroids along the widest axis).

    Returns:
        (order (F,) triangle of each slot, box (N, 2, 3) node boxes, child (N,) first child (-1: leaf; the second is
        child + 1), first (N,), count (N,) a leaf's slots).
    """
    nf = tri.shape[0]
    order = np.arange(nf)
    centre = np.empty((nf, 3))
    for f in range(nf):
        for d in range(3):
            centre[f, d] = (tri[f, 0, d] + tri[f, 1, d] + tri[f, 2, d]) / 3.0
    cap = max(2 * nf, 1)
    box = np.empty((cap, 2, 3))
    child = np.full(cap, -1, dtype=np.int64)
    first = np.zeros(cap, dtype=np.int64)
    count = np.zeros(cap, dtype=np.int64)
    stack = np.empty((128, 3), dtype=np.int64)
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, 0, nf
    top, nodes = 1, 1
    while top > 0:
        top -= 1
        node, b, e = stack[top, 0], stack[top, 1], stack[top, 2]
        for d in range(3):
            box[node, 0, d], box[node, 1, d] = np.inf, -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for s in range(b, e):
            f = order[s]
            for d in range(3):
                for v in range(3):
                    box[node, 0, d] = min(box[node, 0, d], tri[f, v, d])
                    box[node, 1, d] = max(box[node, 1, d], tri[f, v, d])
                clo[d], chi[d] = min(clo[d], centre[f, d]), max(chi[d], centre[f, d])
        if e - b <= _LEAF:
            first[node], count[node] = b, e - b
            continue
        axis = 0
        for d in range(1, 3):
            if chi[d] - clo[d] > chi[axis] - clo[axis]:
                axis = d
        seg = order[b:e].copy()
        keys = np.empty(e - b)
        for s in range(e - b):
            keys[s] = centre[seg[s], axis]
        order[b:e] = seg[np.argsort(keys)]
        mid = (b + e) // 2
        child[node] = nodes
        stack[top, 0], stack[top, 1], stack[top, 2] = nodes, b, mid
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2] = nodes + 1, mid, e
        top += 2
        nodes += 2
    return order, box[:nodes].copy(), child[:nodes].copy(), first[:nodes].copy(), count[:nodes].copy()


@njit(cache=True, nogil=True, inline="always")
def _box2(p: np.ndarray, box: np.ndarray, node: int) -> float:
    s = 0.0
    for d in range(3):
        g = max(box[node, 0, d] - p[d], 0.0, p[d] - box[node, 1, d])
        s += g * g
    return s


@njit(cache=True, nogil=True, inline="always")
def _closest(p: np.ndarray, t: np.ndarray) -> tuple[float, float, float]:
    """The closest point of triangle t (3, 3) to p (Ericson's regions)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = p[0] - ax, p[1] - ay, p[2] - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = p[0] - t[1, 0], p[1] - t[1, 1], p[2] - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return t[1, 0], t[1, 1], t[1, 2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    cpx, cpy, cpz = p[0] - t[2, 0], p[1] - t[2, 1], p[2] - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return t[2, 0], t[2, 1], t[2, 2]
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return t[1, 0] + w * (t[2, 0] - t[1, 0]), t[1, 1] + w * (t[2, 1] - t[1, 1]), t[1, 2] + w * (t[2, 2] - t[1, 2])
    denom = 1.0 / (va + vb + vc)
    v, w = vb * denom, vc * denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w


@njit(cache=True, nogil=True)
def _nearest(
    p: np.ndarray,
    reach: float,
    hint: int,
    tri: np.ndarray,
    normal: np.ndarray,
    order: np.ndarray,
    box: np.ndarray,
    child: np.ndarray,
    first: np.ndarray,
    count: np.ndarray,
    stack: np.ndarray,
) -> tuple[float, float, float, float, int]:
    """(signed distance, nearest point, its triangle) of one point; inf and -1 beyond reach. ``hint`` (a triangle or -1)
    is tried first: a near one makes the tree's search short."""
    best, cos_best, side = reach * reach, -1.0, 1.0
    bx, by, bz = math.nan, math.nan, math.nan
    found = -1
    for visit in range(2):
        if visit == 0:
            if hint < 0:
                continue
            stack[0] = -2 - hint  # a single triangle
        else:
            stack[0] = 0
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            if node >= 0:
                if _box2(p, box, node) > best:
                    continue
                c = child[node]
                if c >= 0:
                    d0, d1 = _box2(p, box, c), _box2(p, box, c + 1)
                    if d0 < d1:  # the nearer child on top
                        stack[top], stack[top + 1] = c + 1, c
                    else:
                        stack[top], stack[top + 1] = c, c + 1
                    top += 2
                    continue
                lo_slot, hi_slot = first[node], first[node] + count[node]
            else:
                lo_slot, hi_slot = -1, 0
            for slot in range(lo_slot, hi_slot):
                f = order[slot] if slot >= 0 else -2 - node
                cx, cy, cz = _closest(p, tri[f])
                ox, oy, oz = p[0] - cx, p[1] - cy, p[2] - cz
                d2 = ox * ox + oy * oy + oz * oz
                if d2 > best * (1.0 + 1e-9) + 1e-30:
                    continue
                dot = ox * normal[f, 0] + oy * normal[f, 1] + oz * normal[f, 2]
                cos = abs(dot) / math.sqrt(d2) if d2 > 0.0 else 1.0
                if d2 < best * (1.0 - 1e-9) or cos > cos_best:
                    best = min(best, d2)
                    cos_best, side = cos, (1.0 if dot <= 0.0 else -1.0)
                    bx, by, bz = cx, cy, cz
                    found = f
    if found < 0:
        return math.inf, bx, by, bz, -1
    return side * math.sqrt(best), bx, by, bz, found


@njit(cache=True, nogil=True)
def _query(
    points: np.ndarray,
    reach: np.ndarray,
    tri: np.ndarray,
    normal: np.ndarray,
    order: np.ndarray,
    box: np.ndarray,
    child: np.ndarray,
    first: np.ndarray,
    count: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Each point's signed distance and nearest point; the previous point's nearest triangle starts the search."""
    n = points.shape[0]
    dist = np.full(n, np.inf)
    near = np.full((n, 3), np.nan)
    stack = np.empty(256, dtype=np.int64)
    hint = -1
    for q in range(n):
        d, bx, by, bz, f = _nearest(points[q], reach[q], hint, tri, normal, order, box, child, first, count, stack)
        if f >= 0:
            dist[q] = d
            near[q, 0], near[q, 1], near[q, 2] = bx, by, bz
            hint = f
    return dist, near


@njit(cache=True, nogil=True)
def _least_along(
    points: np.ndarray,
    sign: np.ndarray,
    flip: float,
    radius: float,
    skull: np.ndarray,
    tol: float,
    tri: np.ndarray,
    normal: np.ndarray,
    order: np.ndarray,
    box: np.ndarray,
    child: np.ndarray,
    first: np.ndarray,
    count: np.ndarray,
) -> tuple[int, float, np.ndarray]:
    """The path's least signed distance to the mesh, to within ``tol``: (sample, distance, the ball's deepest point).

    A point is measured unless the last measured one, less the way between them, bounds it above the least found less
    ``tol`` (a distance changes no faster than the point moves). ``sign[q]`` (+-1, 0: the mesh's own side) sets the
    side, ``flip`` = -1 measures it + outside; with a ``radius`` > 0 a point counts only where c + radius (p - c) / d
    lies below the skull plane z = skull . (x, y, 1) (else its ball's deepest point is in the air).
    """
    n = points.shape[0]
    stack = np.empty(256, dtype=np.int64)
    hint, last = -1, -1
    last_d = math.inf
    best, best_q = math.inf, -1
    deepest = np.full(3, np.nan)
    for stride in (16, 1):  # a coarse pass first gives a good least to skip against
        for q in range(0, n, stride):
            p = points[q]
            if last >= 0:
                move = math.sqrt((p[0] - points[last, 0]) ** 2 + (p[1] - points[last, 1]) ** 2 + (p[2] - points[last, 2]) ** 2)
                if last_d - move > best - tol:
                    continue
            d, bx, by, bz, f = _nearest(p, math.inf, hint, tri, normal, order, box, child, first, count, stack)
            if f < 0:
                continue
            hint = f
            if sign[q] != 0:
                d = sign[q] * abs(d)
            d *= flip
            last, last_d = q, d
            ok = True
            if radius > 0.0 and d != 0.0:
                gx = p[0] + radius * (bx - p[0]) / d
                gy = p[1] + radius * (by - p[1]) / d
                gz = p[2] + radius * (bz - p[2]) / d
                ok = gz <= skull[0] * gx + skull[1] * gy + skull[2]
            if ok and d < best:
                best, best_q = d, q
                if radius > 0.0 and d != 0.0:
                    deepest[0], deepest[1], deepest[2] = gx, gy, gz
        last = -1
    return best_q, best, deepest


class MeshDistance:
    """Exact signed distances (m, + inside) from points to a closed mesh (a bounding-box tree over its triangles)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.tri = np.ascontiguousarray(np.asarray(vertices, dtype=float)[np.asarray(faces, dtype=np.int64)])
        nrm = np.cross(self.tri[:, 1] - self.tri[:, 0], self.tri[:, 2] - self.tri[:, 0])
        self.normal = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        self.order, self.box, self.child, self.first, self.count = _build(tri=self.tri)

    def signed(self, points: np.ndarray, reach: float | np.ndarray = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """(distance (n,), nearest point (n, 3)) of points (n, 3): + inside; inf and NaN beyond ``reach`` (m, one or
        one a point). Points in path order are fastest (each search starts from the previous point's triangle)."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        if len(self.tri) == 0:
            return np.full(len(pts), np.inf), np.full((len(pts), 3), np.nan)
        return _query(
            points=pts,
            reach=np.ascontiguousarray(np.broadcast_to(np.asarray(reach, dtype=float), (len(pts),))),
            tri=self.tri,
            normal=self.normal,
            order=self.order,
            box=self.box,
            child=self.child,
            first=self.first,
            count=self.count,
        )

    def least_along(
        self,
        points: np.ndarray,
        tol: float,
        *,
        sign: np.ndarray | None = None,
        outside: bool = False,
        radius: float = 0.0,
        skull: np.ndarray | None = None,
    ) -> tuple[int, float, np.ndarray]:
        """(sample, least signed distance to within ``tol``, the deepest point) along a path (:func:`_least_along`);
        (-1, inf, NaN) when no point counts."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        if len(self.tri) == 0 or len(pts) == 0:
            return -1, np.inf, np.full(3, np.nan)
        sg = np.zeros(len(pts)) if sign is None else np.ascontiguousarray(sign, dtype=float)
        sk = np.array([0.0, 0.0, np.inf]) if skull is None else np.ascontiguousarray(skull, dtype=float)
        q, d, deepest = _least_along(
            points=pts,
            sign=sg,
            flip=-1.0 if outside else 1.0,
            radius=float(radius),
            skull=sk,
            tol=float(tol),
            tri=self.tri,
            normal=self.normal,
            order=self.order,
            box=self.box,
            child=self.child,
            first=self.first,
            count=self.count,
        )
        return int(q), float(d), deepest
