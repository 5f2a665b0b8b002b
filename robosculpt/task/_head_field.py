"""numba kernels of a closed mesh's exact distance on a grid: a narrow band, then the closest points propagated.

:func:`closest_points` first gives every node within ``band`` of a triangle's bounding box its exact closest
point on that triangle (Ericson, "Real-Time Collision Detection", 5.1.5), keeping the nearest; then two
forward and backward raster sweeps hand each node its 26 neighbours' closest points when nearer (the vector
distance transform of Danielsson, 1980, seeded with exact surface points): each node's distance is then the
exact distance to *a* point of the surface, the nearest one but where a node's nearest triangle is seeded at
no neighbour (a thin Voronoi region; the tests measure the result against trimesh's exact distances).
:mod:`robosculpt.task.head` wraps it; nothing else calls it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Forward and backward sweeps of the propagation (the second changes a few per cent of the nodes by micrometres).
SWEEP_ROUNDS = 2


@njit(cache=True, nogil=True)
def _closest_on_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, out: np.ndarray) -> None:
    """The point of triangle abc nearest p into out (Ericson 5.1.5), in scalars (no temporary arrays)."""
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    apx, apy, apz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        out[0], out[1], out[2] = a[0], a[1], a[2]
        return
    bpx, bpy, bpz = p[0] - b[0], p[1] - b[1], p[2] - b[2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        out[0], out[1], out[2] = b[0], b[1], b[2]
        return
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        s = d1 / (d1 - d3)
        out[0], out[1], out[2] = a[0] + s * abx, a[1] + s * aby, a[2] + s * abz
        return
    cpx, cpy, cpz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        out[0], out[1], out[2] = c[0], c[1], c[2]
        return
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        s = d2 / (d2 - d6)
        out[0], out[1], out[2] = a[0] + s * acx, a[1] + s * acy, a[2] + s * acz
        return
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        s = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[0], out[1], out[2] = b[0] + s * (c[0] - b[0]), b[1] + s * (c[1] - b[1]), b[2] + s * (c[2] - b[2])
        return
    denom = 1.0 / (va + vb + vc)
    v, w = vb * denom, vc * denom
    out[0], out[1], out[2] = a[0] + abx * v + acx * w, a[1] + aby * v + acy * w, a[2] + abz * v + acz * w


@njit(cache=True, nogil=True)
def _seed(
    vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray, h: float, band: float, best: np.ndarray, cp: np.ndarray
) -> None:
    n0, n1, n2 = best.shape
    p = np.empty(3)
    q = np.empty(3)
    for f in range(faces.shape[0]):
        a, b, c = vertices[faces[f, 0]], vertices[faces[f, 1]], vertices[faces[f, 2]]
        i0 = max(int(np.ceil((min(a[0], b[0], c[0]) - band - origin[0]) / h)), 0)
        j0 = max(int(np.ceil((min(a[1], b[1], c[1]) - band - origin[1]) / h)), 0)
        k0 = max(int(np.ceil((min(a[2], b[2], c[2]) - band - origin[2]) / h)), 0)
        i1 = min(int((max(a[0], b[0], c[0]) + band - origin[0]) / h), n0 - 1)
        j1 = min(int((max(a[1], b[1], c[1]) + band - origin[1]) / h), n1 - 1)
        k1 = min(int((max(a[2], b[2], c[2]) + band - origin[2]) / h), n2 - 1)
        for i in range(i0, i1 + 1):
            p[0] = origin[0] + h * i
            for j in range(j0, j1 + 1):
                p[1] = origin[1] + h * j
                for k in range(k0, k1 + 1):
                    p[2] = origin[2] + h * k
                    _closest_on_triangle(p, a, b, c, q)
                    d2 = (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2
                    if d2 < best[i, j, k]:
                        best[i, j, k] = d2
                        cp[i, j, k, :] = q


@njit(cache=True, nogil=True)
def _sweep(origin: np.ndarray, h: float, best: np.ndarray, cp: np.ndarray, forward: bool) -> int:
    n0, n1, n2 = best.shape
    changed = 0
    for ii in range(n0):
        i = ii if forward else n0 - 1 - ii
        x = origin[0] + h * i
        for jj in range(n1):
            j = jj if forward else n1 - 1 - jj
            y = origin[1] + h * j
            for kk in range(n2):
                k = kk if forward else n2 - 1 - kk
                z = origin[2] + h * k
                own = best[i, j, k]
                for di in range(-1, 2):
                    a = i + di
                    if a < 0 or a >= n0:
                        continue
                    for dj in range(-1, 2):
                        b = j + dj
                        if b < 0 or b >= n1:
                            continue
                        for dk in range(-1, 2):
                            c = k + dk
                            if c < 0 or c >= n2 or best[a, b, c] == np.inf:
                                continue
                            ex, ey, ez = x - cp[a, b, c, 0], y - cp[a, b, c, 1], z - cp[a, b, c, 2]
                            d2 = ex * ex + ey * ey + ez * ez
                            if d2 < own * (1.0 - 1e-12):
                                own = d2
                                cp[i, j, k, 0], cp[i, j, k, 1], cp[i, j, k, 2] = cp[a, b, c, 0], cp[a, b, c, 1], cp[a, b, c, 2]
                                changed += 1
                if own < best[i, j, k]:
                    best[i, j, k] = own
    return changed


def closest_points(
    vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray, pitch: float, shape: tuple[int, int, int], band: float
) -> np.ndarray:
    """Unsigned distance (m) of every node of the grid to the mesh (module docstring)."""
    best = np.full(shape, np.inf)
    cp = np.zeros((*shape, 3))
    v = np.ascontiguousarray(vertices, dtype=float)
    _seed(v, np.ascontiguousarray(faces, dtype=np.int64), np.asarray(origin, dtype=float), float(pitch), float(band), best, cp)
    for _ in range(SWEEP_ROUNDS):
        changed = _sweep(np.asarray(origin, dtype=float), float(pitch), best, cp, True)
        changed += _sweep(np.asarray(origin, dtype=float), float(pitch), best, cp, False)
        if changed == 0:
            break
    return np.sqrt(best)
