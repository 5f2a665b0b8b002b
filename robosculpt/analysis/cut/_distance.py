"""Exact point-to-mesh distances (numba): triangles binned on a uniform grid, each query searching the cells within reach.

A query farther than ``reach`` from every triangle gets +inf. The sign (+ inside a closed mesh with outward normals)
is the nearest triangle's side, the tie between triangles sharing the nearest edge or vertex broken by the one that
faces the point most squarely (the angle between its normal and the point's offset the smallest).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["MeshDistance"]


@njit(cache=True, nogil=True)
def _bin(tri: np.ndarray, lo: np.ndarray, cell: float, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ncell = shape[0] * shape[1] * shape[2]
    start = np.zeros(ncell + 1, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for c in range(ncell):
                start[c + 1] += start[c]
            fill = start[:ncell].copy()
            items = np.empty(start[ncell], dtype=np.int64)
        for f in range(tri.shape[0]):
            a = np.empty(3, dtype=np.int64)
            b = np.empty(3, dtype=np.int64)
            for d in range(3):
                m = min(tri[f, 0, d], tri[f, 1, d], tri[f, 2, d])
                M = max(tri[f, 0, d], tri[f, 1, d], tri[f, 2, d])
                a[d] = min(max(int((m - lo[d]) / cell), 0), shape[d] - 1)
                b[d] = min(max(int((M - lo[d]) / cell), 0), shape[d] - 1)
            for i in range(a[0], b[0] + 1):
                for j in range(a[1], b[1] + 1):
                    for k in range(a[2], b[2] + 1):
                        c = (i * shape[1] + j) * shape[2] + k
                        if sweep == 0:
                            start[c + 1] += 1
                        else:
                            items[fill[c]] = f
                            fill[c] += 1
    return start, items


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
def _query(
    points: np.ndarray,
    reach: float,
    tri: np.ndarray,
    normal: np.ndarray,
    lo: np.ndarray,
    cell: float,
    shape: np.ndarray,
    start: np.ndarray,
    items: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    n = points.shape[0]
    dist = np.full(n, np.inf)
    near = np.full((n, 3), np.nan)
    stamp = np.full(tri.shape[0], -1, dtype=np.int64)
    for q in range(n):
        p = points[q]
        best, cos_best, side = reach * reach, -1.0, 1.0
        bx, by, bz = math.nan, math.nan, math.nan
        ci = int(math.floor((p[0] - lo[0]) / cell))
        cj = int(math.floor((p[1] - lo[1]) / cell))
        ck = int(math.floor((p[2] - lo[2]) / cell))
        # the cells' rings around the point's cell, outwards, until none left can hold a nearer triangle
        gap = max(lo[0] - p[0], p[0] - lo[0] - shape[0] * cell, lo[1] - p[1], p[1] - lo[1] - shape[1] * cell, 0.0)
        gap = max(gap, lo[2] - p[2], p[2] - lo[2] - shape[2] * cell)
        s0 = max(int(gap / cell) - 1, 0)
        top = max(shape[0], shape[1], shape[2]) + abs(ci) + abs(cj) + abs(ck)
        for s in range(s0, top + 1):
            if (s - 1) * cell > reach or (s - 1 > 0 and best <= ((s - 1) * cell) ** 2):
                break
            for di in range(-s, s + 1):
                i = ci + di
                if i < 0 or i >= shape[0]:
                    continue
                for dj in range(-s, s + 1):
                    j = cj + dj
                    if j < 0 or j >= shape[1]:
                        continue
                    full = abs(di) == s or abs(dj) == s
                    step = 1 if full else 2 * s
                    for dk in range(-s, s + 1, max(step, 1)):
                        k = ck + dk
                        if k < 0 or k >= shape[2]:
                            continue
                        c = (i * shape[1] + j) * shape[2] + k
                        for e in range(start[c], start[c + 1]):
                            f = items[e]
                            if stamp[f] == q:
                                continue
                            stamp[f] = q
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
        if not math.isnan(bx):
            dist[q] = side * math.sqrt(best)
            near[q, 0], near[q, 1], near[q, 2] = bx, by, bz
    return dist, near


class MeshDistance:
    """Exact signed distances (m, + inside) from points to a closed mesh, within a reach."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, cell: float | None = None) -> None:
        self.tri = np.ascontiguousarray(np.asarray(vertices, dtype=float)[np.asarray(faces, dtype=np.int64)])
        e1, e2 = self.tri[:, 1] - self.tri[:, 0], self.tri[:, 2] - self.tri[:, 0]
        nrm = np.cross(e1, e2)
        self.normal = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        self.lo = self.tri.reshape(-1, 3).min(axis=0)
        span = self.tri.reshape(-1, 3).max(axis=0) - self.lo
        if cell is None:  # about 4 triangles a cell on a surface
            area = 0.5 * float(np.linalg.norm(nrm, axis=1).sum())
            cell = max(math.sqrt(4.0 * area / max(len(self.tri), 1)), float(span.max()) / 256, 1e-9)
        self.cell = float(cell)
        self.shape = np.maximum(np.ceil(span / self.cell).astype(np.int64), 1)
        self.start, self.items = _bin(self.tri, self.lo, self.cell, self.shape)

    def signed(self, points: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """(distance (n,), nearest point (n, 3)) of points (n, 3): + inside, +-inf / NaN beyond ``reach``."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        return _query(
            points=pts,
            reach=float(reach),
            tri=self.tri,
            normal=self.normal,
            lo=self.lo,
            cell=self.cell,
            shape=self.shape,
            start=self.start,
            items=self.items,
        )
