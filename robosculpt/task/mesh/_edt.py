"""numba kernel of the exact Euclidean distance transform of a voxel set, both signs in one call (issue 23, item 5).

scipy's ``distance_transform_edt`` computes the feature transform (the index of every voxel's nearest set voxel,
three int arrays) and the distance from it: some 0.2 s for a million voxels, twice a signed field. Here the squared
distance itself is computed, separably, by Felzenszwalb and Huttenlocher's lower envelope of parabolas
("Distance transforms of sampled functions", Theory of Computing 8, 2012): a pass along the contiguous axis gives
each voxel's squared distance to the nearest set voxel of its row, and a pass along each of the other two axes the
lower envelope of ``f(q) + (p - q)^2`` over the line. Every value is an integer (in voxels squared) held exactly in
int64, so the distances are those of scipy's transform bit for bit (the sqrt of the same integer), ties aside, which
give the same distance. Cached on disk; :mod:`robosculpt.task.mesh.distance_field` wraps it (its input is
checked there); nothing else calls it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Squared distance (voxels^2) of a voxel with no set voxel in reach of its lines yet: larger than any grid's.
INF = np.int64(1) << np.int64(52)


@njit(cache=True, nogil=True)
def _rows(mask: np.ndarray, value: bool, out: np.ndarray) -> None:
    """out[i, j, k] = squared distance along axis 2 to the nearest voxel of row (i, j) with mask == value, or INF."""
    n0, n1, n2 = mask.shape
    for i in range(n0):
        for j in range(n1):
            last = -1
            for k in range(n2):
                if mask[i, j, k] == value:
                    last = k
                    out[i, j, k] = 0
                elif last >= 0:
                    out[i, j, k] = (k - last) * (k - last)
                else:
                    out[i, j, k] = INF
            last = -1
            for k in range(n2 - 1, -1, -1):
                if mask[i, j, k] == value:
                    last = k
                elif last >= 0:
                    d = (last - k) * (last - k)
                    if d < out[i, j, k]:
                        out[i, j, k] = d


@njit(cache=True, nogil=True)
def _envelope(f: np.ndarray, n: int, v: np.ndarray, z: np.ndarray, out: np.ndarray) -> None:
    """out[p] = min over q of f[q] + (p - q)^2, p, q < n (f[q] = INF: no site), by the lower envelope of parabolas."""
    k = -1
    for q in range(n):
        fq = f[q]
        if fq >= INF:
            continue
        if k < 0:
            k = 0
            v[0] = q
            z[0] = -np.inf
            z[1] = np.inf
            continue
        s = ((fq + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        while s <= z[k]:
            k -= 1
            s = ((fq + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    if k < 0:
        for p in range(n):
            out[p] = INF
        return
    k = 0
    for p in range(n):
        while z[k + 1] < p:
            k += 1
        d = p - v[k]
        out[p] = d * d + f[v[k]]


@njit(cache=True, nogil=True)
def _lines(sq: np.ndarray, axis: int) -> None:
    """The envelope pass along ``axis`` (0 or 1) of the squared distances ``sq`` (n0, n1, n2), in place: a slab
    (n, n2) at a time, copied out so that the lines' strided reads stay in the cache."""
    n0, n1, n2 = sq.shape
    n = n0 if axis == 0 else n1
    slab = np.empty((n, n2), dtype=np.int64)
    line = np.empty(n, dtype=np.int64)
    res = np.empty(n, dtype=np.int64)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1, dtype=np.float64)
    for a in range(n1 if axis == 0 else n0):
        slab[:, :] = sq[:, a, :] if axis == 0 else sq[a, :, :]
        for c in range(n2):
            line[:] = slab[:, c]
            if line.max() == 0:  # a line within the set: all 0 already
                continue
            _envelope(line, n, v, z, res)
            slab[:, c] = res
        if axis == 0:
            sq[:, a, :] = slab
        else:
            sq[a, :, :] = slab


@njit(cache=True, nogil=True)
def squared_distances(mask: np.ndarray, value: bool) -> np.ndarray:
    """Squared Euclidean distance (voxels^2, int64) of every voxel of the 3-D ``mask`` to the nearest voxel with
    mask == ``value`` (0 at those voxels; INF when there is none)."""
    sq = np.empty(mask.shape, dtype=np.int64)
    _rows(mask, value, sq)
    _lines(sq, 1)
    _lines(sq, 0)
    return sq


@njit(cache=True, nogil=True)
def signed_field(mask: np.ndarray, pitch: float) -> np.ndarray:
    """Signed distance (m) to the voxel set ``mask`` (3-D bool, with voxels of both kinds): ``(d - 1/2) pitch``
    outside with d the distance (voxels) to the nearest set voxel, ``-(d - 1/2) pitch`` inside with d the distance
    to the nearest voxel outside the set; the arithmetic of scipy's ``where(mask, -(edt(mask) - 0.5),
    edt(~mask) - 0.5) * pitch``."""
    outside = squared_distances(mask, True)
    inside = squared_distances(mask, False)
    out = np.empty(mask.shape, dtype=np.float64)
    n0, n1, n2 = mask.shape
    for i in range(n0):
        for j in range(n1):
            for k in range(n2):
                if mask[i, j, k]:
                    out[i, j, k] = -(np.sqrt(np.float64(inside[i, j, k])) - 0.5) * pitch
                else:
                    out[i, j, k] = (np.sqrt(np.float64(outside[i, j, k])) - 0.5) * pitch
    return out
